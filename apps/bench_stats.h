// apps/bench_stats.h
// Order statistics the `bench` subcommands report: the machines they run on are shared and
// noisy, so a figure is the median of repeated runs, never one run.
#pragma once

#include <algorithm>
#include <vector>

namespace ul::app {

/// The median (the mean of the middle two for an even count); 0 for none.
inline double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

}  // namespace ul::app

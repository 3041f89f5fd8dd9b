// engine/mrf/random_model.cc
// Deterministic (seeded) random models.
#include "engine/mrf/random_model.h"

#include <algorithm>
#include <random>
#include <set>
#include <utility>

namespace ul::mrf {

PairwiseModel MakeRandomModel(const RandomModelSpec& spec) {
  UL_CHECK(spec.num_nodes >= 1 && spec.num_labels >= 1);
  std::mt19937_64 rng(spec.seed);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  const int N = spec.num_nodes, L = spec.num_labels;
  PairwiseModel model(N, L);
  for (int i = 0; i < N; ++i) {
    for (float& c : model.unary(i)) c = uni(rng);
  }
  std::vector<std::pair<int, int>> pairs;
  if (spec.tree) {
    for (int i = 1; i < N; ++i) pairs.emplace_back(int(rng() % uint64_t(i)), i);
  } else {
    long max_edges = long(N) * (N - 1) / 2;
    // With locality every node pairs with its next `span` indices (cyclically) at most.
    if (spec.locality > 0) max_edges = std::min<long>(max_edges, long(N) * std::min(spec.locality, N - 1) / 2);
    const long want = std::min<long>(spec.num_edges, max_edges);
    std::set<std::pair<int, int>> seen;
    while (long(pairs.size()) < want) {
      const int s = int(rng() % uint64_t(N));
      int t;
      if (spec.locality > 0) {
        const int span = std::min(spec.locality, N - 1);
        const int off = 1 + int(rng() % uint64_t(span));
        t = (s + off) % N;
      } else {
        t = int(rng() % uint64_t(N));
      }
      if (s == t) continue;
      const auto key = std::minmax(s, t);
      if (!seen.insert(key).second) continue;
      pairs.emplace_back(s, t);
    }
  }
  std::vector<float> m(size_t(L) * L);
  for (const auto& [s, t] : pairs) {
    for (float& c : m) c = uni(rng);
    const int id = model.AddMatrix(m).value();
    UL_CHECK(model.AddEdge(s, t, id).ok());
  }
  return model;
}

}  // namespace ul::mrf

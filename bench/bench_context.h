// bench/bench_context.h
// The context line every ul_bench run prints: the Highway target that ran. Google Benchmark's
// context is global (a repeated key prints a warning), so every bench file asks for it through
// this one guarded function.
#pragma once

#include <benchmark/benchmark.h>

#include "simd/targets.h"

namespace ul::bench {

/// Adds "simd_target" to the benchmark context, once per process whoever calls it first.
inline bool AddSimdTargetContext() {
  static const bool added = [] {
    benchmark::AddCustomContext("simd_target", ul::simd::DispatchedTargetName());
    return true;
  }();
  return added;
}

/// For a bench file's namespace scope: the context is set before benchmark_main prints it.
inline const bool kSimdTargetContextAdded = AddSimdTargetContext();

}  // namespace ul::bench

// bench/kernels_bench.cc
// Google Benchmark versions of `urbanlabel bench kernels`: each likelihood kernel on the same
// paper-sized random model (6,500 words, 1,055 exemplars, 2 levels) and 64 realistic patches
// (SPEC sections 4 and 7); items = patches, rates in CPU time (the machines are shared).
// Kernels are compared as ratios within one run.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "bench/bench_context.h"
#include "engine/status.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/lockstep_kernels.h"
#include "kernels/random_model.h"
#include "kernels/word_term_tables.h"

namespace {

using ul::kernels::LikelihoodKernel;

struct Fixture {
  ul::kernels::RandomModelOptions options;
  ul::kernels::ExemplarModel model;
  std::vector<std::vector<uint32_t>> patches;
  std::vector<std::span<const uint32_t>> spans;
  explicit Fixture(uint32_t levels) {
    options.num_levels = levels;
    model = ul::kernels::RandomExemplarModel(options);
    for (uint64_t i = 0; i < 64; ++i) patches.push_back(ul::kernels::RandomObservation(model, options, i));
    spans.assign(patches.begin(), patches.end());
  }
};


const Fixture& GetFixture(uint32_t levels) {
  static const Fixture two(2), sixteen(16);
  return levels == 2 ? two : sixteen;
}

void BM_LikelihoodKernel(benchmark::State& state) {
  const auto kernel = static_cast<LikelihoodKernel>(state.range(0));
  const Fixture& f = GetFixture(static_cast<uint32_t>(state.range(1)));
  const auto evaluator = ul::kernels::MakeLikelihoodEvaluator(kernel, f.model);
  std::vector<ul::kernels::LikelihoodOutput> outs(f.patches.size());
  uint64_t terms = 0;
  for (auto _ : state) {
    evaluator->EvaluateBatch(f.spans, outs);
    benchmark::DoNotOptimize(outs.data());
    for (const auto& o : outs) terms += o.terms_evaluated;
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
  state.counters["terms_share"] = double(terms) / (double(state.iterations()) * f.patches.size() *
                                                   f.model.exemplars.num_words *
                                                   double(f.model.exemplars.num_exemplars()));
  state.SetLabel(ul::kernels::LikelihoodKernelName(kernel));
}

// The floor under the dense output form (a log-likelihood for every exemplar): writing the
// E-double outputs of the same 64 patches with full-width stores, nothing computed. The
// full kernels and the one-block bail-outs pay it; sparse_exact lists only the exemplars its
// corrections reach (~28% of them on this model, ~3% on the KITTI one).
void BM_LikelihoodKernelOutputFloor(benchmark::State& state) {
  const Fixture& f = GetFixture(2);
  const size_t E = f.model.exemplars.num_exemplars();
  std::vector<ul::kernels::LikelihoodOutput> outs(f.patches.size());
  for (auto& o : outs) o.log_lik.resize(E);
  for (auto _ : state) {
    for (auto& o : outs) ul::kernels::FillDoubles(o.log_lik.data(), E, -1.0);
    benchmark::DoNotOptimize(outs.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
}
BENCHMARK(BM_LikelihoodKernelOutputFloor)->Unit(benchmark::kMicrosecond);

// The other floor under both bail-outs: finding the touched words (the observed words and their
// children in the Chow-Liu tree, scattered look-ups) of the same 64 patches, nothing evaluated.
// (sparse_exact no longer searches them: its corrections are grouped per observed word at
// build, kernels/sparse_exact.h.)
void BM_LikelihoodKernelFindTouchedFloor(benchmark::State& state) {
  const Fixture& f = GetFixture(2);
  const ul::kernels::WordTermTables tables(f.model);
  std::vector<ul::kernels::TouchedWord> touched;
  for (auto _ : state) {
    for (const auto& p : f.spans) {
      tables.FindTouched(p, &touched);
      benchmark::DoNotOptimize(touched.data());
    }
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
}
BENCHMARK(BM_LikelihoodKernelFindTouchedFloor)->Unit(benchmark::kMicrosecond);

// The floor under any exact inverted-index evaluation, sparse_exact's included: one double
// add per correction (each touched word's posting list: the exemplars off its most frequent
// level), read from one contiguous list per patch into one E-entry scratch, nothing listed,
// reset or written out. Every correction must be added at least once for an exact answer, so
// this rate, against simd_bailout's in the same run, bounds the `sparse_exact >= 10x
// simd_bailout` ratio any such kernel can reach on this model (bench/RESULTS.md, "kernels").
// Per word of a 2-level model, its most frequent level (the base of its posting list).
std::vector<uint32_t> MostFrequentLevels(const ul::kernels::ExemplarSet& ex) {
  const size_t E = ex.num_exemplars();
  std::vector<uint32_t> most_frequent(ex.num_words);
  for (uint32_t q = 0; q < ex.num_words; ++q) {
    size_t ones = 0;
    for (size_t e = 0; e < E; ++e) ones += ex.level(e, q) != 0;
    most_frequent[q] = 2 * ones > E ? 1 : 0;
  }
  return most_frequent;
}

void BM_LikelihoodKernelCorrectionsFloor(benchmark::State& state) {
  const Fixture& f = GetFixture(2);
  const auto& ex = f.model.exemplars;
  const size_t E = ex.num_exemplars();
  const std::vector<uint32_t> most_frequent = MostFrequentLevels(ex);
  const ul::kernels::WordTermTables tables(f.model);
  std::vector<std::vector<uint32_t>> exemplars(f.patches.size());
  std::vector<std::vector<double>> deltas(f.patches.size());
  std::vector<ul::kernels::TouchedWord> touched;
  size_t corrections = 0;
  for (size_t p = 0; p < f.spans.size(); ++p) {
    tables.FindTouched(f.spans[p], &touched);
    for (const auto& t : touched) {
      for (size_t e = 0; e < E; ++e) {
        if (ex.level(e, t.word) == most_frequent[t.word]) continue;
        exemplars[p].push_back(static_cast<uint32_t>(e));
        deltas[p].push_back(0.25 * t.state - 0.5);
      }
    }
    corrections += exemplars[p].size();
  }
  std::vector<double> scratch(E, 0.0);
  for (auto _ : state) {
    for (size_t p = 0; p < f.spans.size(); ++p) {
      double* a = scratch.data();
      const double* d = deltas[p].data();
      for (const uint32_t e : exemplars[p]) a[e] += *d++;
    }
    benchmark::DoNotOptimize(scratch.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
  state.counters["corrections_per_patch"] = double(corrections) / double(f.patches.size());
}
BENCHMARK(BM_LikelihoodKernelCorrectionsFloor)->Unit(benchmark::kMicrosecond);

// The same corrections read where an inverted index keeps them: per word one posting list (all
// words' lists in one array, exemplars ascending, one delta each), walked word by word over each
// patch's touched words into one E-entry scratch, one double add each, nothing listed, reset
// or written out. Against CorrectionsFloor it prices reading ~57 short lists at scattered
// places of a 1.5 MB index instead of one list made for the patch beforehand; it is the floor
// of a kernel that reads per-word lists (sparse_exact reads ~29 merged bundles a patch).
void BM_LikelihoodKernelListsFloor(benchmark::State& state) {
  const Fixture& f = GetFixture(2);
  const auto& ex = f.model.exemplars;
  const size_t E = ex.num_exemplars();
  const std::vector<uint32_t> most_frequent = MostFrequentLevels(ex);
  std::vector<uint32_t> list_begin(ex.num_words + 1, 0), list_exemplar;
  std::vector<double> list_delta;
  for (uint32_t q = 0; q < ex.num_words; ++q) {
    for (size_t e = 0; e < E; ++e) {
      if (ex.level(e, q) == most_frequent[q]) continue;
      list_exemplar.push_back(static_cast<uint32_t>(e));
      list_delta.push_back(0.25 * (q % 4) - 0.5);
    }
    list_begin[q + 1] = static_cast<uint32_t>(list_exemplar.size());
  }
  const ul::kernels::WordTermTables tables(f.model);
  std::vector<std::vector<uint32_t>> touched_words(f.patches.size());
  std::vector<ul::kernels::TouchedWord> touched;
  for (size_t p = 0; p < f.spans.size(); ++p) {
    tables.FindTouched(f.spans[p], &touched);
    for (const auto& t : touched) touched_words[p].push_back(t.word);
  }
  std::vector<double> scratch(E, 0.0);
  for (auto _ : state) {
    double* a = scratch.data();
    for (const auto& words : touched_words) {
      for (const uint32_t q : words) {
        const double* d = list_delta.data() + list_begin[q];
        const uint32_t* const end = list_exemplar.data() + list_begin[q + 1];
        for (const uint32_t* e = list_exemplar.data() + list_begin[q]; e != end; ++e) a[*e] += *d++;
      }
    }
    benchmark::DoNotOptimize(scratch.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
}
BENCHMARK(BM_LikelihoodKernelListsFloor)->Unit(benchmark::kMicrosecond);

void KernelArgs(benchmark::internal::Benchmark* b) {
  for (int levels : {2, 16}) {
    for (LikelihoodKernel k : ul::kernels::AllLikelihoodKernels()) b->Args({int(k), levels});
  }
  b->ArgNames({"kernel", "levels"})->Unit(benchmark::kMicrosecond);
}
BENCHMARK(BM_LikelihoodKernel)->Apply(KernelArgs);

}  // namespace

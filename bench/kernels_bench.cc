// bench/kernels_bench.cc
// Google Benchmark versions of `urbanlabel bench kernels`: each likelihood kernel on the same
// paper-sized random model (6,500 words, 1,055 exemplars, 2 levels) and 64 realistic patches
// (SPEC sections 4 and 7); items = patches, rates in CPU time (the machines are shared).
// Kernels are compared as ratios within one run.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "bench/bench_context.h"
#include "bench/correction_floors.h"
#include "engine/status.h"
#include "kernels/class_log_sums.h"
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

// The floors under any exact per-exemplar inverted-index evaluation on this model (bench/correction_floors.h;
// arg 0: CorrectionFloors::AddContiguous, one list per patch made beforehand; 1:
// AddPerWordLists, the same corrections read from per-word posting lists, ~57 short lists a
// patch at scattered places of a 1.5 MB index; sparse_exact reads ~29 bundles a patch, ~172 block
// entries, kernels/sparse_exact.h).
void BM_LikelihoodKernelCorrectionsFloor(benchmark::State& state) {
  const Fixture& f = GetFixture(2);
  ul::bench::RunCorrectionFloor(state, ul::bench::CorrectionFloors(f.model, f.spans), f.patches.size());
}
BENCHMARK(BM_LikelihoodKernelCorrectionsFloor)->ArgName("lists")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void KernelArgs(benchmark::internal::Benchmark* b) {
  for (int levels : {2, 16}) {
    for (LikelihoodKernel k : ul::kernels::AllLikelihoodKernels()) b->Args({int(k), levels});
  }
  b->ArgNames({"kernel", "levels"})->Unit(benchmark::kMicrosecond);
}
BENCHMARK(BM_LikelihoodKernel)->Apply(KernelArgs);

// The class posterior (eq. 4) alone, from outputs made once beforehand in the kernel's own form
// (arg kernel: LikelihoodKernel; simd_bailout: survivors, sparse_exact: sparse, simd_full: dense), as the
// classifier computes it: ClassLogSums::Posterior (uniform priors),
// for the same 64 patches of the 2-level random model. Items = patches; set against
// BM_LikelihoodKernel's rate of the same kernel.
void BM_ClassPosteriorFromOutput(benchmark::State& state) {
  const auto kernel = static_cast<LikelihoodKernel>(state.range(0));
  const Fixture& f = GetFixture(2);
  const auto evaluator = ul::kernels::MakeLikelihoodEvaluator(kernel, f.model);
  std::vector<ul::kernels::LikelihoodOutput> outs(f.patches.size());
  evaluator->EvaluateBatch(f.spans, outs);
  const auto& cls = f.model.exemplars.exemplar_class;
  const size_t K = f.options.num_classes;
  const ul::kernels::ClassLogSums sums(cls, K, evaluator->SparseBaseline());
  const std::vector<double> priors(K, 1.0);
  std::vector<uint32_t> members(K, 0);
  for (uint16_t c : cls) ++members[c];
  std::vector<double> posterior(K);
  double listed = 0;
  for (const auto& o : outs) {
    const bool dense = o.form == ul::kernels::LikelihoodOutput::Form::kDense;
    listed += double(dense ? o.num_exemplars : o.exemplars.size());
  }
  for (auto _ : state) {
    for (const auto& o : outs) {
      sums.Posterior(o, priors, members, posterior);
      benchmark::DoNotOptimize(posterior.data());
    }
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(f.patches.size()));
  state.counters["listed"] = listed / double(outs.size());
  state.SetLabel(ul::kernels::LikelihoodKernelName(kernel));
}
BENCHMARK(BM_ClassPosteriorFromOutput)
    ->ArgName("kernel")
    ->Arg(int(LikelihoodKernel::kSimdBailout))
    ->Arg(int(LikelihoodKernel::kSparseExact))
    ->Arg(int(LikelihoodKernel::kSimdFull))
    ->Unit(benchmark::kMicrosecond);

}  // namespace

// bench/classify_bench.cc
// The classification stage of `label` (SPEC sections 2-3; paper eqs. 1, 4, 11) on the 20 KITTI
// frames of `urbanlabel bench pipeline` (semantickitti-mini 00 and 02, frames 0-9): the whole
// stage per frame and its parts (standardise + quantise, observations, exemplar likelihoods,
// class posterior). Single core (one OpenMP thread); CPU time.
// Model: UL_BENCH_MODEL (a file from `urbanlabel train --sequences 00`), else trained here from
// sequence 00 with the default config (the same bytes as that command's).
// Run: build/release/bench/ul_bench --benchmark_filter='StageKitti|PosteriorsKitti' (plus
// --benchmark_repetitions=3 --benchmark_report_aggregates_only=true for medians).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>

#include "bench/bench_context.h"
#include "bench/correction_floors.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/learn/frame_classification.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"

namespace ul::learn {
namespace {

struct KittiStage {
  std::vector<TrainingFrame> frames;  ///< 00 then 02, frames 0-9 each, front-end row order
  size_t first_02 = 0;                ///< index in `frames` of sequence 02's first frame
  std::optional<TrainedModel> model;
  std::optional<ExemplarClassifier> classifier;
  std::string error;
};

const KittiStage& Stage() {
  static const KittiStage s = [] {
    KittiStage k;
    const char* root_env = std::getenv("UL_KITTI_MINI");
    const std::string root = root_env ? root_env : "/work/shared/data/semantickitti-mini";
    auto dataset = io::Dataset::Open(root, std::vector<std::string>{"00", "02"});
    if (!dataset.ok()) {
      k.error = "KITTI mini data missing (set UL_KITTI_MINI): " + dataset.status().message();
      return k;
    }
    std::vector<FrameRef> refs;
    for (const auto& seq : dataset->sequences()) {
      for (size_t i = 0; i < seq.size() && i < 10; ++i) refs.push_back({&seq, i});
    }
    auto frames = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, /*require_labels=*/false);
    if (!frames.ok()) {
      k.error = frames.status().message();
      return k;
    }
    k.frames = std::move(*frames);
    k.first_02 = static_cast<size_t>(
        std::count_if(refs.begin(), refs.end(), [](const FrameRef& r) { return r.sequence->name() == "00"; }));
    if (const char* path = std::getenv("UL_BENCH_MODEL")) {
      auto m = LoadModel(path);
      if (!m.ok()) {
        k.error = m.status().message();
        return k;
      }
      k.model = std::move(*m);
    } else {
      std::vector<TrainingFrame> train;
      for (size_t i = 0; i < refs.size(); ++i) {
        if (refs[i].sequence->name() == "00") train.push_back(k.frames[i]);
      }
      auto class_map = io::ClassMap::Load("semantickitti");
      auto trained = class_map.ok() ? Train(train, *class_map, LearnConfig{}) : Result<TrainingResult>(class_map.status());
      if (!trained.ok()) {
        k.error = trained.status().message();
        return k;
      }
      k.model = std::move(trained->model);
    }
    auto classifier = MakeClassifier(*k.model);
    if (!classifier.ok()) {
      k.error = classifier.status().message();
      return k;
    }
    k.classifier = std::move(*classifier);
    return k;
  }();
  return s;
}

bool Ready(benchmark::State& state) {
  omp_set_num_threads(1);
  if (!Stage().error.empty()) {
    state.SkipWithError(Stage().error.c_str());
    return false;
  }
  return true;
}

void PerFrameCounters(benchmark::State& state, size_t frames) {
  state.counters["ms_per_frame"] = benchmark::Counter(static_cast<double>(frames) * 1e-3,
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * frames));
}

// The whole stage per frame: quantise, observations, posteriors, normalised to float per patch.
// Arg 0: through ClassifyFrame (engine/learn/training.h, the reference path: standardised copy,
// Observations, one vector per patch); arg 1: ClassifyFramePosteriors, as `label` runs it.
void BM_ClassifyStageKitti(benchmark::State& state) {
  if (!Ready(state)) return;
  const KittiStage& k = Stage();
  const bool fused = state.range(0) == 1;
  const size_t K = k.classifier->num_classes();
  std::vector<float> posteriors;
  std::vector<double> flat;
  FrameClassificationScratch scratch;
  for (auto _ : state) {
    for (const TrainingFrame& f : k.frames) {
      const size_t P = f.num_patches();
      if (fused) {
        (void)ClassifyFramePosteriors(*k.model, *k.classifier, f.feature_values(), f.point_patch, P, &flat, &scratch);
      } else {
        auto post = ClassifyFrame(*k.model, *k.classifier, f.feature_values(), f.point_patch, P);
        flat.resize(P * K);
        for (size_t p = 0; p < P; ++p) std::copy(post->posteriors[p].begin(), post->posteriors[p].end(), &flat[p * K]);
      }
      posteriors.resize(P * K);
      for (size_t p = 0; p < P; ++p) {
        double sum = 0;
        for (size_t c = 0; c < K; ++c) sum += flat[p * K + c];
        for (size_t c = 0; c < K; ++c) {
          posteriors[p * K + c] = sum > 0 ? static_cast<float>(flat[p * K + c] / sum) : 1.0f / float(K);
        }
      }
      benchmark::DoNotOptimize(posteriors.data());
    }
  }
  PerFrameCounters(state, k.frames.size());
}
BENCHMARK(BM_ClassifyStageKitti)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Standardisation and the seeded word look-up of every feature row.
void BM_QuantiseStageKitti(benchmark::State& state) {
  if (!Ready(state)) return;
  const KittiStage& k = Stage();
  uint64_t checksum = 0;  // of every word in order: equal before and after an exact speed-up
  for (auto _ : state) {
    checksum = 0;
    for (const TrainingFrame& f : k.frames) {
      auto words = QuantiseFeatures(*k.model, f.feature_values());
      for (uint32_t w : *words) checksum = (checksum * 1000003 + w) % 1000000007;
      benchmark::DoNotOptimize(words->data());
    }
  }
  PerFrameCounters(state, k.frames.size());
  state.counters["words_checksum"] = static_cast<double>(checksum);
}
BENCHMARK(BM_QuantiseStageKitti)->Unit(benchmark::kMillisecond);

// Every patch of every frame through sparse_exact (eq. 11) and the class posterior (eq. 4),
// words given. Arg 0: the scalar reference posterior (one std::exp per exemplar, over the
// output expanded to E entries); arg 1: from the sparse output itself
// (kernels/class_log_sums.h), as ExemplarClassifier runs it; arg 2: the likelihoods alone;
// arg 3: the SIMD dense posterior (kernels/class_posterior.h) over the expanded output, the
// classifier's path before the sparse form.
void BM_PatchPosteriorsKitti(benchmark::State& state) {
  if (!Ready(state)) return;
  const KittiStage& k = Stage();
  std::vector<Observations> obs;
  size_t patches = 0;
  for (const TrainingFrame& f : k.frames) {
    auto words = QuantiseFeatures(*k.model, f.feature_values());
    obs.push_back(ObservationsFromPointWords(*words, f.point_patch, f.num_patches(),
                                             static_cast<uint32_t>(k.model->vocabulary.size())));
    patches += f.num_patches();
  }
  const auto evaluator = kernels::MakeLikelihoodEvaluator(kernels::LikelihoodKernel::kSparseExact,
                                                          k.classifier->model());
  const auto& cls = k.classifier->model().exemplars.exemplar_class;
  const auto& priors = k.classifier->priors();
  const std::vector<uint32_t> members = ClassMemberCounts(cls, priors.size());
  const kernels::ClassLogSums sums(cls, priors.size(), evaluator->SparseBaseline());
  std::vector<double> posterior(priors.size()), dense;
  kernels::LikelihoodOutput out;
  const auto fast_posterior = [&] {
    sums.Posterior(out, priors, members, posterior);
  };
  for (auto _ : state) {
    for (const Observations& o : obs) {
      for (size_t p = 0; p < o.size(); ++p) {
        if (o.row(p).empty()) continue;
        evaluator->Evaluate(o.row(p), &out);
        if (state.range(0) == 0) {
          out.ToDense(&dense);
          posterior = PosteriorFromLogLikelihoodsRef(dense, cls, priors);
        } else if (state.range(0) == 1) {
          fast_posterior();
        } else if (state.range(0) == 3) {
          out.ToDense(&dense);
          PosteriorFromLogLikelihoods(dense, cls, priors, members, posterior);
        }
        benchmark::DoNotOptimize(posterior.data());
        benchmark::DoNotOptimize(out.log_lik.data());
      }
    }
  }
  PerFrameCounters(state, k.frames.size());
  state.counters["patches_per_frame"] = static_cast<double>(patches) / static_cast<double>(k.frames.size());
  if (state.range(0) == 1 || state.range(0) == 3) {
    // Untimed: the largest relative difference of any class posterior from the reference's.
    double worst = 0.0;
    for (const Observations& o : obs) {
      for (size_t p = 0; p < o.size(); ++p) {
        if (o.row(p).empty()) continue;
        evaluator->Evaluate(o.row(p), &out);
        out.ToDense(&dense);
        const auto want = PosteriorFromLogLikelihoodsRef(dense, cls, priors);
        if (state.range(0) == 1) {
          fast_posterior();
        } else {
          PosteriorFromLogLikelihoods(dense, cls, priors, members, posterior);
        }
        for (size_t c = 0; c < want.size(); ++c) {
          if (want[c] > 0.0) worst = std::max(worst, std::abs(posterior[c] - want[c]) / want[c]);
        }
      }
    }
    state.counters["max_rel_diff_vs_ref"] = worst;
  }
}
BENCHMARK(BM_PatchPosteriorsKitti)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond);

// The first 100 non-empty patches of sequence 02 (Ready() first).
const std::vector<std::vector<uint32_t>>& KittiPatches() {
  static const std::vector<std::vector<uint32_t>> patches = [] {
    const KittiStage& k = Stage();
    std::vector<std::vector<uint32_t>> out;
    for (size_t i = k.first_02; i < k.frames.size(); ++i) {
      const TrainingFrame& f = k.frames[i];
      auto words = QuantiseFeatures(*k.model, f.feature_values());
      const Observations o = ObservationsFromPointWords(*words, f.point_patch, f.num_patches(),
                                                        static_cast<uint32_t>(k.model->vocabulary.size()));
      for (size_t p = 0; p < o.size() && out.size() < 100; ++p) {
        if (!o.row(p).empty()) out.emplace_back(o.row(p).begin(), o.row(p).end());
      }
    }
    return out;
  }();
  return patches;
}

// `urbanlabel bench kernels --model M --sequences 02` as a Google Benchmark: each likelihood
// kernel (arg 0: LikelihoodKernel) on the first 100 non-empty patches of sequence 02 (model from
// 00), EvaluateBatch over all of them per iteration; arg 1 = 1 adds the class posterior (eq. 4)
// from each output as ExemplarClassifier computes it. Items = patches, CPU time.
void BM_LikelihoodKernelKitti(benchmark::State& state) {
  if (!Ready(state)) return;
  const KittiStage& k = Stage();
  const std::vector<std::span<const uint32_t>> spans(KittiPatches().begin(), KittiPatches().end());
  const auto kernel = static_cast<kernels::LikelihoodKernel>(state.range(0));
  const auto& model = k.classifier->model();
  const auto evaluator = kernels::MakeLikelihoodEvaluator(kernel, model);
  const auto& priors = k.classifier->priors();
  const std::vector<uint32_t> members = ClassMemberCounts(model.exemplars.exemplar_class, priors.size());
  const kernels::ClassLogSums sums(model.exemplars.exemplar_class, priors.size(), evaluator->SparseBaseline());
  std::vector<kernels::LikelihoodOutput> outs(spans.size());
  std::vector<double> posterior(priors.size());
  for (auto _ : state) {
    evaluator->EvaluateBatch(spans, outs);
    if (state.range(1) == 1) {
      for (const auto& out : outs) {
        sums.Posterior(out, priors, members, posterior);
        benchmark::DoNotOptimize(posterior.data());
      }
    }
    benchmark::DoNotOptimize(outs.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * spans.size()));
  state.SetLabel(std::string(kernels::LikelihoodKernelName(kernel)) + (state.range(1) ? "+posterior" : ""));
}
BENCHMARK(BM_LikelihoodKernelKitti)
    ->ArgsProduct({{0, 1, 2, 3, 4}, {0, 1}})
    ->ArgNames({"kernel", "posterior"})
    ->Unit(benchmark::kMicrosecond);

// The class posterior (eq. 4) alone on the same 100 patches and model as BM_LikelihoodKernelKitti:
// each kernel's outputs (arg 0: simd_bailout, survivors or dense; sparse_exact, sparse; simd_full,
// dense: all 4,693 exemplars) made once
// beforehand, then ClassLogSums::Posterior per patch (eq. 4 from the output form), as
// ExemplarClassifier runs it. Items = patches, CPU time.
void BM_ClassPosteriorFromOutputKitti(benchmark::State& state) {
  if (!Ready(state)) return;
  const std::vector<std::span<const uint32_t>> spans(KittiPatches().begin(), KittiPatches().end());
  const auto kernel = static_cast<kernels::LikelihoodKernel>(state.range(0));
  const auto& model = Stage().classifier->model();
  const auto evaluator = kernels::MakeLikelihoodEvaluator(kernel, model);
  const auto& priors = Stage().classifier->priors();
  const std::vector<uint32_t> members = ClassMemberCounts(model.exemplars.exemplar_class, priors.size());
  const kernels::ClassLogSums sums(model.exemplars.exemplar_class, priors.size(), evaluator->SparseBaseline());
  std::vector<kernels::LikelihoodOutput> outs(spans.size());
  evaluator->EvaluateBatch(spans, outs);
  std::vector<double> posterior(priors.size());
  for (auto _ : state) {
    for (const auto& out : outs) {
      sums.Posterior(out, priors, members, posterior);
      benchmark::DoNotOptimize(posterior.data());
    }
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * spans.size()));
  state.SetLabel(kernels::LikelihoodKernelName(kernel));
}
BENCHMARK(BM_ClassPosteriorFromOutputKitti)
    ->ArgName("kernel")
    ->Arg(static_cast<int>(kernels::LikelihoodKernel::kSimdBailout))
    ->Arg(static_cast<int>(kernels::LikelihoodKernel::kSparseExact))
    ->Arg(static_cast<int>(kernels::LikelihoodKernel::kSimdFull))
    ->Unit(benchmark::kMicrosecond);

// The floors under any exact per-exemplar inverted-index evaluation (bench/correction_floors.h) on the same
// 100 patches and model as BM_LikelihoodKernelKitti, to set against its simd_bailout and
// sparse_exact rates in the same run (arg 0: one contiguous list per patch made beforehand; 1:
// the same corrections read from per-word posting lists).
void BM_LikelihoodKernelKittiCorrectionsFloor(benchmark::State& state) {
  if (!Ready(state)) return;
  const std::vector<std::span<const uint32_t>> spans(KittiPatches().begin(), KittiPatches().end());
  bench::RunCorrectionFloor(state, bench::CorrectionFloors(Stage().classifier->model(), spans), spans.size());
}
BENCHMARK(BM_LikelihoodKernelKittiCorrectionsFloor)->ArgName("lists")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace ul::learn

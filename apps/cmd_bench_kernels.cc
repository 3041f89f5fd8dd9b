// apps/cmd_bench_kernels.cc
// `urbanlabel bench kernels`: speed and outcome of every likelihood kernel against scalar_full
// on the same patches (SPEC sections 4 and 7; paper Sect. 5.6): a random paper-sized model, or a
// trained model (engine/learn) on the KITTI frames' patches.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/frontend/frontend.h"
#include "engine/io/atomic_file.h"
#include "engine/learn/classifier.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/model_file.h"
#include "engine/learn/observations.h"
#include "engine/learn/training.h"
#include "kernels/bailout_bounds.h"
#include "kernels/kernel_comparison.h"
#include "kernels/random_model.h"
#include "simd/targets.h"

namespace ul::app {
namespace {

struct BenchKernelsArgs {
  bool random = false;
  std::string model, data, sequences, simd_target, json;
  kernels::RandomModelOptions model_options;
  kernels::BailoutOptions bailout;
  uint32_t patches = 100;
  double min_seconds = 0.3;
};

// The non-empty patch observations of every frame of `sequences` (comma-separated; empty: all)
// under `root`: front end, then the model's quantiser (SPEC section 2, steps 1-6).
std::vector<std::vector<uint32_t>> PatchesFromData(const learn::TrainedModel& model,
                                                   const std::string& root,
                                                   const std::string& sequences, size_t max_patches) {
  std::vector<std::string> wanted;
  for (size_t b = 0; b < sequences.size();) {
    const size_t e = std::min(sequences.find(',', b), sequences.size());
    if (e > b) wanted.push_back(sequences.substr(b, e - b));
    b = e + 1;
  }
  const uint32_t V = model.exemplar_model.exemplars.num_words;
  std::vector<std::vector<uint32_t>> patches;
  size_t frames = 0;
  for (const FrameRef& f : ListKittiFrames(root)) {
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), f.sequence) == wanted.end()) continue;
    ++frames;
    const io::Scene scene = LoadKittiFrame(root, f.sequence, f.frame, f.index);
    auto front = frontend::RunFrontend(scene, model.config.frontend);
    if (!front.ok()) throw CommandError{"bench kernels: " + f.sequence + "/" + f.frame + ": " + front.status().message()};
    std::vector<uint32_t> point_patch(front->feature_point.size(), learn::kNoPatch);
    for (size_t r = 0; r < point_patch.size(); ++r) {
      const int32_t p = front->patches.patch_of_point[front->feature_point[r]];
      if (p >= 0) point_patch[r] = static_cast<uint32_t>(p);
    }
    auto words = learn::QuantiseFeatures(model, front->features);
    if (!words.ok()) throw CommandError{"bench kernels: " + f.sequence + "/" + f.frame + ": " + words.status().message()};
    const auto obs = learn::ObservationsFromPointWords(*words, point_patch, front->patches.patches.size(), V);
    for (size_t r = 0; r < obs.size() && patches.size() < max_patches; ++r) {
      if (!obs.row(r).empty()) patches.emplace_back(obs.row(r).begin(), obs.row(r).end());
    }
    if (patches.size() >= max_patches) break;
  }
  if (frames == 0) throw CommandError{"bench kernels: no frames of sequences '" + sequences + "' under '" + root + "'"};
  if (patches.empty()) throw CommandError{"bench kernels: the frames under '" + root + "' gave no patches"};
  return patches;
}

// The bail-out and random-model settings through the learn side's own checks (the kernels
// abort on what these refuse: NaN passes CLI11's range checks), each problem named by its option.
void CheckSettings(const BenchKernelsArgs& a) {
  const auto fail = [](const std::string& option, const frontend::ConfigProblem& p) {
    throw CommandError{"bench kernels: " + option + " = " + p.value + "; expected " + p.expected};
  };
  learn::ClassifierConfig classifier;
  classifier.bailout = a.bailout;
  if (const auto p = learn::ValidateClassifierConfig(classifier)) {
    // The option of each config key the check may name (a key without one is named as such).
    const std::pair<const char*, const char*> options[] = {
        {"bailout_epsilon", "--epsilon"}, {"margin_nats", "--margin"}, {"posterior_tolerance", "--posterior-tolerance"}};
    std::string option = "classifier." + p->field;
    for (const auto& [key, flag] : options) {
      if (p->field == key) option = flag;
    }
    fail(option, *p);
  }
  if (!(a.min_seconds >= 0.0 && a.min_seconds <= 600.0)) {
    throw CommandError{"bench kernels: --min-seconds = " + std::to_string(a.min_seconds) + "; expected in [0, 600]"};
  }
  if (!a.random) return;
  // The random model's true positive rate is fixed (0.35), so only --false-positive can be out of range.
  const kernels::SensorModel sensor{a.model_options.true_positive, a.model_options.false_positive};
  if (const auto p = learn::ValidateSensorConfig(sensor)) fail("--false-positive", *p);
  // The reference layout holds one level byte per exemplar and word; the kernels' copies a few more.
  const uint64_t levels = uint64_t{a.model_options.num_words} * a.model_options.num_exemplars;
  if (levels > (uint64_t{1} << 30)) {
    throw CommandError{"bench kernels: --words " + std::to_string(a.model_options.num_words) + " x --exemplars " +
                       std::to_string(a.model_options.num_exemplars) + " is " + std::to_string(levels) +
                       " exemplar-word levels; expected at most 2^30 (1 GiB in the reference layout alone)"};
  }
}

int RunBenchKernels(const BenchKernelsArgs& a) {
  const bool from_model = !a.model.empty();
  if (from_model == a.random) {
    throw CommandError{"bench kernels: give either --random or --model M (with --data ROOT --sequences S)"};
  }
  if (!from_model && (!a.data.empty() || !a.sequences.empty())) {
    throw CommandError{"bench kernels: --data and --sequences need --model"};
  }
  CheckSettings(a);
  if (!a.simd_target.empty() && !simd::ForceTarget(a.simd_target)) {
    std::string have;
    for (const auto& t : simd::AvailableTargetNames()) have += (have.empty() ? "" : ", ") + t;
    throw CommandError{"bench kernels: --simd-target '" + a.simd_target +
                       "' is not available on this machine (available: " + have + ")"};
  }
  kernels::ExemplarModel model;
  std::vector<std::vector<uint32_t>> patches;
  std::string source = "random model";
  uint32_t num_classes = a.model_options.num_classes;
  if (from_model) {
    auto trained = learn::LoadModel(a.model);
    if (!trained.ok()) throw CommandError{"bench kernels: " + trained.status().message()};
    const std::string root = a.data.empty() ? DefaultKittiRoot() : a.data;
    patches = PatchesFromData(*trained, root, a.sequences, a.patches);
    model = std::move(trained->exemplar_model);
    num_classes = static_cast<uint32_t>(trained->class_names.size());
    source = "model '" + a.model + "' on " + root;
  } else {
    model = kernels::RandomExemplarModel(a.model_options);
    for (uint32_t i = 0; i < a.patches; ++i) patches.push_back(kernels::RandomObservation(model, a.model_options, i));
  }
  double observed = 0;
  for (const auto& p : patches) observed += p.size();
  kernels::KernelComparisonOptions options;
  options.bailout = a.bailout;
  options.min_seconds = a.min_seconds;
  const auto stats = kernels::CompareKernels(model, patches, options);

  std::printf("bench kernels: %s, %u words, %zu exemplars, %u levels, %u classes, "
              "TP %.2f FP %.2f; %zu patches, %.1f observed words on average; SIMD target %s\n",
              source.c_str(), model.exemplars.num_words, model.exemplars.num_exemplars(),
              model.exemplars.num_levels, num_classes, model.sensor.true_positive,
              model.sensor.false_positive, patches.size(), observed / patches.size(),
              simd::DispatchedTargetName().c_str());
  std::printf("bail-out: epsilon %g, %s, block %u words, margin %g nats, posterior tolerance %g "
              "(class-aware margin %.2f nats)\n",
              a.bailout.epsilon, a.bailout.hoeffding ? "Hoeffding" : "Bennett",
              a.bailout.block_words ? a.bailout.block_words : 32u, a.bailout.margin_nats,
              a.bailout.posterior_tolerance,
              kernels::ClassPosteriorMargin(model.exemplars.exemplar_class, a.bailout.posterior_tolerance));
  std::printf("%-15s %12s %9s %11s %10s %14s %12s %s\n", "kernel", "patches/s", "speedup", "terms",
              "top-class", "max-post-diff", "posterior/s", "target");
  nlohmann::json json = nlohmann::json::object();
  for (const auto& s : stats) {
    const char* name = kernels::LikelihoodKernelName(s.kernel);
    std::printf("%-15s %12.1f %8.2fx %10.4f%% %9.2f%% %14.3g %12.1f %s\n", name, s.patches_per_s,
                s.speedup, 100 * s.terms_evaluated, 100 * s.top_class_agreement,
                s.max_posterior_diff, s.posterior_patches_per_s, s.simd_target.c_str());
    json[name] = {{"patches_per_s", s.patches_per_s},
                  {"speedup", s.speedup},
                  {"terms_evaluated", s.terms_evaluated},
                  {"top_class_agreement", s.top_class_agreement},
                  {"max_posterior_diff", s.max_posterior_diff},
                  {"posterior_patches_per_s", s.posterior_patches_per_s},
                  {"simd_target", s.simd_target}};
  }
  // Each kernel's figures (CompareKernels times every kernel; all zero for one it did not).
  const auto of = [&](kernels::LikelihoodKernel k) -> kernels::KernelRunStats {
    for (const auto& s : stats) {
      if (s.kernel == k) return s;
    }
    return {};
  };
  const auto rate = [&](kernels::LikelihoodKernel k) { return of(k).patches_per_s; };
  const auto posterior_rate = [&](kernels::LikelihoodKernel k) { return of(k).posterior_patches_per_s; };
  using K = kernels::LikelihoodKernel;
  std::printf("ratios: simd_full/scalar_full %.1fx, simd_bailout/scalar_bailout %.1fx, "
              "scalar_bailout/scalar_full %.1fx, simd_bailout/simd_full %.1fx, "
              "sparse_exact/simd_bailout %.1fx\n",
              rate(K::kSimdFull) / rate(K::kScalarFull), rate(K::kSimdBailout) / rate(K::kScalarBailout),
              rate(K::kScalarBailout) / rate(K::kScalarFull), rate(K::kSimdBailout) / rate(K::kSimdFull),
              rate(K::kSparseExact) / rate(K::kSimdBailout));
  std::printf("up to the class posterior (eq. 4): sparse_exact/simd_bailout %.1fx, "
              "simd_bailout/scalar_bailout %.1fx\n",
              posterior_rate(K::kSparseExact) / posterior_rate(K::kSimdBailout),
              posterior_rate(K::kSimdBailout) / posterior_rate(K::kScalarBailout));
  // The speed targets (SPEC section 7, issue 6) against this run's rates, each ratio rounded down
  // (a shown figure never passes a target it missed); a bail-out's also needs the top class of
  // >= 99.5% of the patches unchanged.
  struct Target {
    K fast, slow;
    double at_least;
    bool keeps_top_class;
  };
  std::printf("targets, this run (%s):\n", simd::DispatchedTargetName().c_str());
  for (const Target& t : {Target{K::kSimdFull, K::kScalarFull, 10.0, false},
                          Target{K::kSimdBailout, K::kScalarBailout, 8.0, false},
                          Target{K::kScalarBailout, K::kScalarFull, 20.0, true},
                          Target{K::kSimdBailout, K::kSimdFull, 20.0, true},
                          Target{K::kSparseExact, K::kSimdBailout, 10.0, false}}) {
    const double ratio = rate(t.fast) / rate(t.slow);
    const bool top_class_kept = !t.keeps_top_class || of(t.fast).top_class_agreement >= 0.995;
    const std::string name = std::string(kernels::LikelihoodKernelName(t.fast)) + " >= " +
                             std::to_string(static_cast<int>(t.at_least)) + "x " +
                             kernels::LikelihoodKernelName(t.slow);
    std::printf("  %-36s %8.1fx  %s%s\n", name.c_str(), std::floor(ratio * 10) / 10,  // never shown above
                ratio >= t.at_least && top_class_kept ? "met" : "MISSED",
                t.keeps_top_class ? (top_class_kept ? " (top class kept >= 99.5%)" : " (top class kept < 99.5%)") : "");
  }
  if (!a.json.empty()) {
    const Status st = io::WriteFileAtomic(a.json, json.dump(2) + "\n");
    if (!st.ok()) throw CommandError{"bench kernels: --json: " + st.ToString()};
  }
  return 0;
}

const CommandRegistrar kRegistrar{
    "bench kernels",
    "Compare the likelihood kernels (scalar/SIMD, full/bail-out, sparse) against scalar_full",
    [](CLI::App* sub) {
      auto a = std::make_shared<BenchKernelsArgs>();
      sub->add_flag("--random", a->random, "Use a random paper-sized model (kernels/random_model.h)");
      sub->add_option("--model", a->model, "Trained model file (.ulm, engine/learn)");
      sub->add_option("--data", a->data, "KITTI-layout data root (with --model; default: the "
                                         "shared semantickitti-mini)");
      sub->add_option("--sequences", a->sequences,
                      "Comma-separated sequences to take patches from (with --model; default all)");
      sub->add_option("--simd-target", a->simd_target,
                      "Force a Highway target: avx512|avx2|sse4|ssse3|scalar (default: best; also "
                      "env UL_SIMD_TARGET)");
      sub->add_option("--json", a->json, "Write the table as JSON, one object per kernel");
      sub->add_option("--patches", a->patches, "Patches (observations) to evaluate (with --model: at most)")
          ->default_val(100)->check(CLI::Range(1u, 100000u));
      sub->add_option("--words", a->model_options.num_words, "Random model: vocabulary size")
          ->default_val(6500)->check(CLI::Range(1u, 1000000u));
      sub->add_option("--exemplars", a->model_options.num_exemplars, "Random model: exemplars")
          ->default_val(1055)->check(CLI::Range(1u, 1000000u));
      sub->add_option("--levels", a->model_options.num_levels, "Random model: existence levels")
          ->default_val(2)->check(CLI::Range(1u, 16u));
      sub->add_option("--classes", a->model_options.num_classes, "Random model: classes")
          ->default_val(7)->check(CLI::Range(1u, 1000u));
      // The bail-out and sensor settings are range-checked by CheckSettings (the learn side's
      // checks); CLI11's own range check lets NaN through.
      sub->add_option("--false-positive", a->model_options.false_positive,
                      "Random model: sensor false-positive rate, in [0, true positive rate 0.35)")
          ->default_val(0.0);
      sub->add_option("--seed", a->model_options.seed, "Random model seed")->default_val(1);
      sub->add_option("--epsilon", a->bailout.epsilon, "Bail-out probability, in (0, 1)")->default_val(1e-6);
      sub->add_flag("--hoeffding", a->bailout.hoeffding, "Hoeffding instead of Bennett");
      sub->add_option("--block-words", a->bailout.block_words, "Words per bail-out block (0: 32)")
          ->default_val(0)->check(CLI::Range(0u, 1u << 20));
      sub->add_option("--margin", a->bailout.margin_nats, "Extra nats on every threshold, >= 0")->default_val(0.0);
      sub->add_option("--posterior-tolerance", a->bailout.posterior_tolerance,
                      "Class-aware bail-out: discarded exemplars move no class posterior by more "
                      "than this (0: the paper's test alone), >= 0")
          ->default_val(1e-2);
      sub->add_option("--min-seconds", a->min_seconds, "Minimum timing per kernel, in [0, 600]")->default_val(0.3);
      return [a] { return RunBenchKernels(*a); };
    }};

}  // namespace
}  // namespace ul::app

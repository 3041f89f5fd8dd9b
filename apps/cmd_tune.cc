// apps/cmd_tune.cc
// `urbanlabel tune`: picks the MRF's pairwise weights and temporal term on the training drives
// alone (engine/label/pairwise_tuning.h) and writes them to <model>.mrf.json for `label`.
// Folds: every training sequence is cut into --folds consecutive blocks of frames; fold k holds
// out block k of every sequence. Each fold's model is trained, with the model's own config, on
// the other blocks only, so no frame is labelled by a model that saw it, and each fold model
// has seen every drive (holding out whole drives instead leaves a fold model far weaker than
// the final one, which favours heavier smoothing than the final model wants).
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <span>
#include <nlohmann/json.hpp>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/eval/evaluate.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/label/pairwise_tuning.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"

namespace ul::app {
namespace {

struct TuneArgs {
  std::string model, data = DefaultKittiRoot(), out;
  std::vector<std::string> sequences, terms, patch_weights;
  int folds = 3, threads = 0, window = 3, history = 1;
  size_t scored_per_block = 100;
  double min_purity = 0.5;
  std::string spill_features = "auto";
  bool quiet = false;
};

// Frames `indices` of `sequence`, held out together in fold `fold`.
struct Block {
  const io::Sequence* sequence = nullptr;
  std::vector<size_t> indices;
  int fold = 0;
  std::string name() const { return RangeName(indices); }
  std::string RangeName(std::span<const size_t> run) const {
    return sequence->name() + "/" + sequence->frame_id(run.front()) + ".." + sequence->frame_id(run.back());
  }
  // The frames its fold labels and scores under every candidate: all, or the `max_scored` at its
  // centre (consecutive, so each keeps its online window of earlier frames). The grid's time
  // grows with them: 0.6-1.1 s a candidate for 300 frames on 2 cores (idle or loaded), 737
  // candidates by default (bench/RESULTS.md "learn", session 10).
  std::vector<size_t> Scored(size_t max_scored) const {
    if (max_scored == 0 || indices.size() <= max_scored) return indices;
    const auto first = indices.begin() + ptrdiff_t((indices.size() - max_scored) / 2);
    return {first, first + ptrdiff_t(max_scored)};
  }
};

std::vector<Block> MakeBlocks(const io::Dataset& dataset, int folds) {
  std::vector<Block> blocks;
  for (const io::Sequence& seq : dataset.sequences()) {
    for (int f = 0; f < folds; ++f) {
      Block b{&seq, {}, f};
      for (size_t i = seq.size() * size_t(f) / size_t(folds);
           i < seq.size() * size_t(f + 1) / size_t(folds); ++i) {
        b.indices.push_back(i);
      }
      if (!b.indices.empty()) blocks.push_back(std::move(b));
    }
  }
  return blocks;
}

nlohmann::json ScoresJson(const label::HeldOutScores& s) {
  return {{"per_patch", s.per_patch}, {"per_point", s.per_point}};
}

int RunTune(const TuneArgs& a) {
  const auto progress = [&](std::string_view m) {
    if (!a.quiet) std::fprintf(stderr, "[tune] %.*s\n", static_cast<int>(m.size()), m.data());
  };
  const learn::TrainedModel model = ValueOrThrow(learn::LoadModel(a.model));
  const io::ClassMap class_map = ValueOrThrow(io::ClassMap::Load(model.class_map_name));
  const io::Dataset dataset = ValueOrThrow(io::Dataset::Open(a.data, a.sequences));
  if (dataset.sequences().empty()) throw CommandError{"no sequences under '" + a.data + "'"};
  if (a.folds < 2) throw CommandError{"--folds must be >= 2"};
  // Before the folds are trained and labelled, which takes minutes.
  if (const Status s = eval::CheckMinPurity(a.min_purity, "tune"); !s.ok()) throw CommandError{s.message()};
  const std::vector<Block> blocks = MakeBlocks(dataset, a.folds);

  std::vector<learn::FrameRef> refs;
  std::vector<size_t> block_begin;  // first ref of each block
  for (const Block& b : blocks) {
    block_begin.push_back(refs.size());
    for (size_t i : b.indices) refs.push_back({b.sequence, i});
  }
  block_begin.push_back(refs.size());
  std::vector<learn::TrainingFrame> frames = ValueOrThrow(learn::RunFrontendOnFrames(
      refs, model.config.frontend, a.threads, /*require_labels=*/true, progress,
      ValueOrThrow(learn::FeatureSpillPolicy::FromMode(a.spill_features))));

  label::LabelConfig config;
  config.window = a.window;
  config.history = a.history;
  std::vector<label::HeldOutFold> folds;
  nlohmann::json fold_names = nlohmann::json::array(), scored_fold_names = nlohmann::json::array();
  for (int k = 0; k < a.folds; ++k) {
    std::string held_out;
    for (const Block& b : blocks) {
      if (b.fold == k) held_out += (held_out.empty() ? "" : ", ") + b.name();
    }
    if (held_out.empty()) continue;
    progress("fold " + std::to_string(k + 1) + "/" + std::to_string(a.folds) +
             ": training without " + held_out);
    // The fold's training frames are moved in and back out, in block order: a copy would hold
    // the drives' features twice (a 300-frame drive: 640 MB of them).
    std::vector<learn::TrainingFrame> training;
    std::vector<size_t> taken;
    for (size_t b = 0; b < blocks.size(); ++b) {
      if (blocks[b].fold == k) continue;
      for (size_t i = block_begin[b]; i < block_begin[b + 1]; ++i) {
        taken.push_back(i);
        training.push_back(std::move(frames[i]));
      }
    }
    Result<learn::TrainingResult> fold_model = learn::Train(training, class_map, model.config, {});
    for (size_t j = 0; j < taken.size(); ++j) frames[taken[j]] = std::move(training[j]);
    learn::TrainingResult trained = ValueOrThrow(std::move(fold_model));
    std::shared_ptr<const label::Labeller> labeller =
        ValueOrThrow(label::Labeller::Create(std::move(trained.model), config));
    std::string scored_names;
    for (const Block& b : blocks) {
      if (b.fold != k) continue;
      const std::vector<size_t> scored = b.Scored(a.scored_per_block);
      scored_names += (scored_names.empty() ? "" : ", ") + b.RangeName(scored);
      folds.push_back(ValueOrThrow(label::PrepareHeldOutFold(labeller, *b.sequence, scored, a.threads)));
    }
    if (scored_names != held_out) progress("  scoring " + scored_names + " (--scored-per-block)");
    fold_names.push_back(held_out);
    scored_fold_names.push_back(scored_names);
  }
  progress("scoring the grid on the held-out frames");
  label::TuningGrid grid;
  if (!a.terms.empty()) {
    grid.terms.clear();
    for (const std::string& t : a.terms) grid.terms.push_back(*mrf::ParseTemporalTerm(t));
  }
  if (!a.patch_weights.empty()) {
    grid.patch_weights.clear();
    for (const std::string& w : a.patch_weights) {
      grid.patch_weights.push_back(*mrf::ParsePatchWeight(w));
    }
  }
  // A line every ~10 s and at the end: a long drive's grid takes minutes (each candidate solves
  // every held-out window).
  const auto start = std::chrono::steady_clock::now();
  auto last_line = start;
  const auto grid_progress = [&](size_t done, size_t total, const label::TuningCandidate& best) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - last_line < std::chrono::seconds(10)) return;
    last_line = now;
    const double elapsed = std::chrono::duration<double>(now - start).count();
    char line[200];
    std::snprintf(line, sizeof line,
                  "grid %zu/%zu candidates, %.0f s, ETA %.0f s; best so far %s, %s %.2f / %.2f (%.3f / %.3f)", done,
                  total, elapsed, elapsed / double(done) * double(total - done),
                  mrf::PatchWeightName(best.weights.patch_weight), mrf::TemporalTermName(best.weights.temporal_term),
                  best.weights.lambda_s, best.weights.lambda_t, best.spatiotemporal.per_patch,
                  best.spatiotemporal.per_point);
    progress(line);
  };
  const label::TuningResult result =
      ValueOrThrow(label::TunePairwiseWeights(folds, grid, a.min_purity, a.threads, grid_progress));

  // The best candidate of each term, and the paper's term at the untuned defaults.
  std::printf("held-out mean F0.5 (per patch / per point), online window %d, history %d:\n",
              a.window, a.history);
  std::printf("  %-38s %.3f / %.3f\n", "pre-MRF", result.pre_mrf.per_patch,
              result.pre_mrf.per_point);
  const label::PairwiseWeights defaults;
  for (const auto& c : result.candidates) {
    if (c.weights.temporal_term == defaults.temporal_term && c.weights.lambda_s == defaults.lambda_s &&
        c.weights.lambda_t == defaults.lambda_t && c.weights.patch_weight == defaults.patch_weight) {
      char name[64];
      std::snprintf(name, sizeof name, "%s %.2f / %.2f (untuned default)",
                    mrf::TemporalTermName(c.weights.temporal_term), c.weights.lambda_s,
                    c.weights.lambda_t);
      std::printf("  %-38s %.3f / %.3f\n", name, c.spatiotemporal.per_patch,
                  c.spatiotemporal.per_point);
    }
  }
  for (mrf::PatchWeight patch_weight : grid.patch_weights) {
    for (mrf::TemporalTerm term : grid.terms) {
      const label::TuningCandidate* best = nullptr;
      for (const auto& c : result.candidates) {
        if (c.weights.patch_weight == patch_weight && c.weights.temporal_term == term &&
            c.weights.lambda_t > 0.0f &&
            (!best || c.spatiotemporal.objective() > best->spatiotemporal.objective())) {
          best = &c;
        }
      }
      if (!best) continue;
      char name[80];
      std::snprintf(name, sizeof name, "best %s, %s: %.2f / %.2f",
                    mrf::PatchWeightName(patch_weight), mrf::TemporalTermName(term),
                    best->weights.lambda_s, best->weights.lambda_t);
      std::printf("  %-44s %.3f / %.3f\n", name, best->spatiotemporal.per_patch,
                  best->spatiotemporal.per_point);
    }
  }
  const label::TuningCandidate& chosen = result.candidates[result.best];
  nlohmann::json scored = nlohmann::json::array();  // every candidate, for comparing data sets
  for (const auto& c : result.candidates) {
    scored.push_back({mrf::TemporalTermName(c.weights.temporal_term), c.weights.lambda_s,
                      c.weights.lambda_t, c.spatiotemporal.per_patch, c.spatiotemporal.per_point,
                      mrf::PatchWeightName(c.weights.patch_weight)});
  }
  nlohmann::json provenance = {
      {"data", a.data},
      {"held_out", fold_names},
      {"scored", scored_fold_names},
      {"scored_per_block", a.scored_per_block},
      {"window", a.window},
      {"history", a.history},
      {"min_purity", a.min_purity},
      {"candidates", result.candidates.size()},
      {"pre_mrf", ScoresJson(result.pre_mrf)},
      {"chosen", ScoresJson(chosen.spatiotemporal)},
      {"grid", {{"columns", {"temporal_term", "lambda_s", "lambda_t", "per_patch", "per_point",
                              "patch_weight"}},
                {"rows", scored}}},
  };
  const std::string out = a.out.empty() ? label::PairwiseWeightsPath(a.model).string() : a.out;
  if (const Status s = label::SavePairwiseWeights(chosen.weights, provenance.dump(), out); !s.ok()) {
    throw CommandError{s.message()};
  }
  std::printf(
      "chosen: lambda_s %.2f, lambda_t %.2f, temporal term %s, patch weight %s (%.3f / %.3f) "
      "-> %s\n",
      chosen.weights.lambda_s, chosen.weights.lambda_t,
      mrf::TemporalTermName(chosen.weights.temporal_term),
      mrf::PatchWeightName(chosen.weights.patch_weight), chosen.spatiotemporal.per_patch,
      chosen.spatiotemporal.per_point, out.c_str());
  return 0;
}

const CommandRegistrar kTune{
    "tune",
    "Choose the MRF's pairwise weights on held-out training frames (writes <model>.mrf.json)",
    [](CLI::App* sub) {
      auto a = std::make_shared<TuneArgs>();
      sub->add_option("--model", a->model, "Model from `urbanlabel train` on these sequences")
          ->required();
      sub->add_option("--data", a->data, "KITTI-layout root (holds sequences/)")->capture_default_str();
      sub->add_option("--sequences", a->sequences,
                      "The model's training sequences (never the ones you evaluate)")
          ->required();
      sub->add_option("--folds", a->folds,
                      "Consecutive blocks each sequence is cut into; fold k holds out block k "
                      "of every sequence")
          ->capture_default_str();
      sub->add_option("--scored-per-block", a->scored_per_block,
                      "Held-out frames labelled under every candidate, at most, per block: a consecutive run at "
                      "the block's centre (0: all; the grid's time grows with them, 0.6-1.1 s a candidate for "
                      "300 frames on 2 cores)")
          ->capture_default_str();
      sub->add_option("--window", a->window, "Frames per joint MRF (W), as for label")
          ->capture_default_str();
      sub->add_option("--history", a->history, "Temporal edges to frames i-1..i-history")
          ->capture_default_str();
      sub->add_option("--min-purity", a->min_purity, "Patches scored per patch: purity >= this")
          ->capture_default_str();
      sub->add_option("--spill-features", a->spill_features, learn::kFeatureSpillModeHelp)
          ->check(CLI::IsMember(learn::FeatureSpillPolicy::ModeNames()))
          ->capture_default_str();
      sub->add_option("--terms", a->terms, "Temporal terms to try (default: all)")
          ->delimiter(',')
          ->check(CLI::IsMember(mrf::TemporalTermNames()));
      sub->add_option("--patch-weights", a->patch_weights,
                      "Patch-size weightings of the MRF to try: uniform (the paper's), "
                      "log_points, sqrt_points, points (default: all)")
          ->delimiter(',')
          ->check(CLI::IsMember(mrf::PatchWeightNames()));
      sub->add_option("--out", a->out, "Weights file (default: <model>.mrf.json)");
      sub->add_option("--threads", a->threads, "Worker threads (0: all cores)")->capture_default_str();
      sub->add_flag("--quiet", a->quiet, "No progress messages");
      return std::function<int()>([a] { return RunTune(*a); });
    }};

}  // namespace
}  // namespace ul::app

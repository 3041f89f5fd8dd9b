// engine/label/pairwise_tuning.cc
// Held-out scoring of pairwise weights: the expensive part (front end, classification, links)
// runs once per fold; each candidate costs one TRW-S solve per held-out frame.
#include "engine/label/pairwise_tuning.h"

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "engine/eval/evaluate.h"
#include "engine/io/atomic_file.h"

namespace ul::label {
namespace fs = std::filesystem;

fs::path PairwiseWeightsPath(const fs::path& model_path) {
  return fs::path(model_path.string() + ".mrf.json");
}

Status SavePairwiseWeights(const PairwiseWeights& weights, const std::string& provenance_json,
                           const fs::path& path) {
  nlohmann::json j;
  // Through the float's shortest decimal form, so that 0.03f is written 0.03, not 0.029999...
  const auto decimal = [](float v) { return std::stod(std::to_string(v)); };
  j["lambda_s"] = decimal(weights.lambda_s);
  j["lambda_t"] = decimal(weights.lambda_t);
  j["temporal_term"] = mrf::TemporalTermName(weights.temporal_term);
  j["patch_weight"] = mrf::PatchWeightName(weights.patch_weight);
  if (!provenance_json.empty()) j["tuning"] = nlohmann::json::parse(provenance_json);
  return io::WriteFileAtomic(path, j.dump(2) + "\n");
}

Result<std::optional<PairwiseWeights>> LoadPairwiseWeights(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::optional<PairwiseWeights>();
  UL_ASSIGN_OR_RETURN(std::string text, io::ReadFile(path));
  const auto bad = [&](const std::string& what) {
    return Status(ErrorCode::kCorruptData, path.string() + ": " + what);
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // Not only parse_error: a number past a double's range throws out_of_range even from the
    // non-throwing parse (found by tests/fuzz).
    return bad(std::string("not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object()) return bad("not a JSON object");
  PairwiseWeights w;
  // What a file without the key was tuned with, whatever today's defaults.
  w.temporal_term = mrf::TemporalTerm::kPotts;
  w.patch_weight = mrf::PatchWeight::kUniform;
  for (auto [key, out] : {std::pair{"lambda_s", &w.lambda_s}, std::pair{"lambda_t", &w.lambda_t}}) {
    if (!j.contains(key) || !j[key].is_number()) return bad(std::string("no number \"") + key + "\"");
    // Checked as a double: one past a float's range would not convert.
    const double v = j[key].get<double>();
    if (!(std::isfinite(v) && v >= 0.0 && v <= std::numeric_limits<float>::max())) {
      return bad(std::string(key) + " must be >= 0 (and a float)");
    }
    *out = static_cast<float>(v);
  }
  if (j.contains("temporal_term")) {
    if (!j["temporal_term"].is_string()) return bad("\"temporal_term\" must be a string");
    const auto term = mrf::ParseTemporalTerm(j["temporal_term"].get<std::string>());
    if (!term) return bad("unknown temporal_term '" + j["temporal_term"].get<std::string>() + "'");
    w.temporal_term = *term;
  }
  if (j.contains("patch_weight")) {
    if (!j["patch_weight"].is_string()) return bad("\"patch_weight\" must be a string");
    const auto weight = mrf::ParsePatchWeight(j["patch_weight"].get<std::string>());
    if (!weight) return bad("unknown patch_weight '" + j["patch_weight"].get<std::string>() + "'");
    w.patch_weight = *weight;
  }
  return std::optional<PairwiseWeights>(w);
}

Result<HeldOutFold> PrepareHeldOutFold(std::shared_ptr<const Labeller> labeller,
                                       const io::Sequence& sequence,
                                       std::span<const size_t> indices, int threads) {
  HeldOutFold fold;
  fold.frames.resize(indices.size());
  std::vector<Status> status(indices.size());
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t(0), indices.size(), [&](size_t i) {
      auto r = labeller->ComputeFrame(sequence, indices[i]);
      if (r.ok()) fold.frames[i] = std::move(r).value();
      else status[i] = r.status();
    });
  });
  for (const Status& s : status) UL_RETURN_IF_ERROR(s);
  std::vector<const FrameResult*> earlier;
  for (FrameResult& f : fold.frames) {
    UL_RETURN_IF_ERROR(labeller->LinkToEarlier(&f, earlier));
    earlier.push_back(&f);
  }
  fold.labeller = std::move(labeller);
  return fold;
}

void AddToConfusions(const FrameResult& f, std::span<const int> labels, const io::ClassMap& map,
                     double min_purity, eval::ConfusionMatrix* per_patch,
                     eval::ConfusionMatrix* per_point) {
  for (int p = 0; p < f.num_patches; ++p) {
    const int label = labels[size_t(p)];
    if (f.truth[p].majority >= 0 && f.truth[p].purity >= min_purity) {
      per_patch->Add(label, f.truth[p].majority);
    }
    if (f.scene.labels.empty()) continue;
    for (uint32_t sp : f.patch_points[p]) {
      const int truth = map.ClassOf(f.scene.labels[sp]);
      if (truth != io::ClassMap::kIgnore) per_point->Add(label, truth);
    }
  }
}

namespace {

HeldOutScores Score(const eval::ConfusionMatrix& per_patch, const eval::ConfusionMatrix& per_point) {
  return {eval::ScoreConfusion(per_patch).mean_f05.value_or(0.0),
          eval::ScoreConfusion(per_point).mean_f05.value_or(0.0)};
}

// The frames of the online window of fold.frames[target]: those within W - 1 frames before it.
std::vector<const FrameResult*> OnlineWindow(const HeldOutFold& fold, size_t target) {
  const int W = fold.labeller->config().window;
  const FrameResult& t = fold.frames[target];
  std::vector<const FrameResult*> members;
  for (size_t i = 0; i <= target; ++i) {
    if (fold.frames[i].frame_index + size_t(W - 1) >= t.frame_index) members.push_back(&fold.frames[i]);
  }
  return members;
}

}  // namespace

std::vector<PairwiseWeights> GridCandidates(const TuningGrid& grid) {
  std::vector<PairwiseWeights> out;
  for (mrf::PatchWeight patch_weight : grid.patch_weights) {
    for (mrf::TemporalTerm term : grid.terms) {
      for (float lambda_s : grid.lambda_s) {
        for (float lambda_t : grid.lambda_t) {
          // Without a temporal weight every term is the same MRF: score it once. Without any
          // pairwise weight the labels are the argmax under every patch weighting (w_p > 0
          // scales a unary, never reorders it): once in all, under the first weighting.
          if (lambda_t == 0.0f && term != grid.terms.front()) continue;
          if (lambda_t == 0.0f && lambda_s == 0.0f && patch_weight != grid.patch_weights.front()) continue;
          out.push_back({lambda_s, lambda_t, term, patch_weight});
        }
      }
    }
  }
  return out;
}

Result<TuningResult> TunePairwiseWeights(std::span<const HeldOutFold> folds, const TuningGrid& grid,
                                         double min_purity, int threads, const TuningProgressFn& progress) {
  if (folds.empty() || grid.lambda_s.empty() || grid.lambda_t.empty() || grid.terms.empty() ||
      grid.patch_weights.empty()) {
    return Status(ErrorCode::kInvalidArgument, "tune: no held-out folds or an empty grid");
  }
  UL_RETURN_IF_ERROR(eval::CheckMinPurity(min_purity, "tune"));
  const int K = folds[0].labeller->class_map().num_classes();
  TuningResult result;
  {
    eval::ConfusionMatrix patch(K), point(K);
    for (const HeldOutFold& fold : folds) {
      for (const FrameResult& f : fold.frames) {
        AddToConfusions(f, f.pre_mrf_labels, fold.labeller->class_map(), min_purity, &patch, &point);
      }
    }
    result.pre_mrf = Score(patch, point);
  }
  const std::vector<PairwiseWeights> candidates = GridCandidates(grid);
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  for (const PairwiseWeights& weights : candidates) {
    TuningCandidate c;
    c.weights = weights;
    eval::ConfusionMatrix patch(K), point(K);
    for (const HeldOutFold& fold : folds) {
      const Labeller& labeller = *fold.labeller;
      UL_ASSIGN_OR_RETURN(const PairwiseCosts costs,
                          MakePairwiseCosts(labeller.model(), K, weights.lambda_s, weights.lambda_t,
                                            weights.temporal_term, weights.patch_weight));
      std::vector<Result<std::vector<int>>> labels(fold.frames.size(), std::vector<int>{});
      arena.execute([&] {
        tbb::parallel_for(size_t(0), fold.frames.size(), [&](size_t i) {
          const std::vector<const FrameResult*> window = OnlineWindow(fold, i);
          labels[i] = labeller.SolveWindow(window, window.size() - 1, labeller.config().window > 1, "", &costs);
        });
      });
      for (size_t i = 0; i < fold.frames.size(); ++i) {
        if (!labels[i].ok()) return labels[i].status();
        AddToConfusions(fold.frames[i], *labels[i], labeller.class_map(), min_purity, &patch, &point);
      }
    }
    c.spatiotemporal = Score(patch, point);
    const double best_so_far =
        result.candidates.empty() ? -1.0 : result.candidates[result.best].spatiotemporal.objective();
    if (c.spatiotemporal.objective() > best_so_far) result.best = result.candidates.size();
    result.candidates.push_back(c);
    if (progress) progress(result.candidates.size(), candidates.size(), result.candidates[result.best]);
  }
  return result;
}

}  // namespace ul::label

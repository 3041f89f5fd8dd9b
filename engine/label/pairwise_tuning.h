// engine/label/pairwise_tuning.h
// Choosing the MRF's pairwise weights (lambda_s, lambda_t) and temporal term on data that is
// never evaluated: the paper's remedy for over-smoothing (Sect. 6.2; SPEC section 5: "fitted on
// validation data"). `urbanlabel tune` trains fold models on part of the training drives, labels
// the held-out part with every candidate of a grid, keeps the best and writes it beside the
// model, where `urbanlabel label` picks it up.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "engine/eval/metrics.h"
#include "engine/label/labeller.h"
#include "engine/mrf/potentials.h"
#include "engine/status.h"

namespace ul::label {

struct PairwiseWeights {
  float lambda_s = LabelConfig{}.lambda_s;
  float lambda_t = LabelConfig{}.lambda_t;
  mrf::TemporalTerm temporal_term = LabelConfig{}.temporal_term;
  mrf::PatchWeight patch_weight = LabelConfig{}.patch_weight;
};

/// Where `tune` writes a model's weights and `label` looks for them: "<model>.mrf.json".
std::filesystem::path PairwiseWeightsPath(const std::filesystem::path& model_path);
/// {"lambda_s": .., "lambda_t": .., "temporal_term": "potts", "patch_weight": "uniform",
/// "tuning": <provenance>}; atomic. Files without "temporal_term" or "patch_weight" (earlier
/// sessions') read as Potts and uniform, the model they were tuned with.
Status SavePairwiseWeights(const PairwiseWeights& weights, const std::string& provenance_json,
                           const std::filesystem::path& path);
/// std::nullopt when the file does not exist; kCorruptData naming the path and key when it
/// does but is not a weights file (a bad term name, a negative or non-finite weight).
Result<std::optional<PairwiseWeights>> LoadPairwiseWeights(const std::filesystem::path& path);

/// Held-out frames of one sequence, consecutive, computed and linked by a labeller whose model
/// never saw them (several blocks of one fold share their fold's labeller).
struct HeldOutFold {
  std::shared_ptr<const Labeller> labeller;
  std::vector<FrameResult> frames;  ///< in frame order
};
/// Computes frames `indices` (ascending) of `sequence` with `labeller` (up to `threads` at a
/// time) and links each to the ones before it within the labeller's history.
Result<HeldOutFold> PrepareHeldOutFold(std::shared_ptr<const Labeller> labeller,
                                       const io::Sequence& sequence,
                                       std::span<const size_t> indices, int threads);

/// Mean F0.5 over the classes present, per patch (majority truth of purity >= min_purity, as
/// `eval` scores) and per point of the patches (each point's own truth).
struct HeldOutScores {
  double per_patch = 0.0;
  double per_point = 0.0;
  double objective() const { return 0.5 * (per_patch + per_point); }
};
/// Adds frame `f`'s patches labelled `labels` to the two confusions (K classes each).
void AddToConfusions(const FrameResult& f, std::span<const int> labels, const io::ClassMap& map,
                     double min_purity, eval::ConfusionMatrix* per_patch,
                     eval::ConfusionMatrix* per_point);

struct TuningGrid {
  std::vector<float> lambda_s = {0.0f, 0.01f, 0.02f, 0.03f, 0.05f};
  /// 0 included: where no weight helps the held-out frames, the MRF is switched off.
  std::vector<float> lambda_t = {0.0f, 0.1f, 0.2f, 0.3f, 0.5f, 1.0f, 2.0f};
  std::vector<mrf::TemporalTerm> terms = mrf::AllTemporalTerms();  ///< Potts first
  std::vector<mrf::PatchWeight> patch_weights = mrf::AllPatchWeights();  ///< uniform first
};

struct TuningCandidate {
  PairwiseWeights weights;
  HeldOutScores spatiotemporal;  ///< online windows of the labeller's W and history
};

struct TuningResult {
  HeldOutScores pre_mrf;
  /// Grid order: patch weight, then term, then lambda_s, then lambda_t (lambda_t = 0 under the
  /// first term only; lambda_s = lambda_t = 0, the pre-MRF labelling, under the first patch
  /// weight only).
  std::vector<TuningCandidate> candidates;
  /// Highest objective; the earliest of equals (uniform unaries, Potts, smaller weights first).
  size_t best = 0;
};

/// The grid's candidates in TuningResult::candidates' order (with its skips).
std::vector<PairwiseWeights> GridCandidates(const TuningGrid& grid);

/// After each candidate is scored: how many are done, of how many, and the best so far.
using TuningProgressFn = std::function<void(size_t done, size_t total, const TuningCandidate& best)>;

/// Labels every held-out frame of every fold from its online window (the frame and the W - 1
/// before it among the fold's frames) under each candidate, pooling the confusions of all folds.
/// kInvalidArgument for an empty grid or no folds.
Result<TuningResult> TunePairwiseWeights(std::span<const HeldOutFold> folds, const TuningGrid& grid,
                                         double min_purity, int threads, const TuningProgressFn& progress = {});

}  // namespace ul::label

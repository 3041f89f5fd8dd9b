// engine/learn/training.h
// Training orchestration (SPEC section 2 steps 5-7, section 3, section 5): from labelled training
// frames in plain arrays (the front end's output) to a TrainedModel, and the per-patch posteriors
// of one frame with a trained model.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "engine/learn/chow_liu.h"
#include "engine/learn/classifier.h"
#include "engine/learn/config.h"
#include "engine/learn/model_file.h"
#include "engine/learn/observations.h"
#include "engine/learn/patch_labels.h"
#include "engine/status.h"

namespace ul::learn {

/// Points outside every patch carry this patch index.
inline constexpr uint32_t kNoPatch = 0xFFFFFFFFu;

class MappedFeatures;  // engine/learn/feature_spill.h

/// One training frame as the front end produces it.
struct TrainingFrame {
  uint32_t feature_dim = 35;
  /// num_points x feature_dim, raw (not standardised), row-major, on the heap; empty once the
  /// front end spilled them to its scratch file (engine/learn/feature_spill.h). Read them only
  /// through feature_values(), which sees either storage.
  std::vector<float> features;
  std::shared_ptr<const MappedFeatures> mapping;  ///< set when the features lie in the mapping
  std::span<const float> mapped_features;          ///< this frame's rows in `mapping`
  /// The raw features wherever they lie: the mapped rows of a spilled frame, else `features`.
  std::span<const float> feature_values() const {
    return mapping ? mapped_features : std::span<const float>(features);
  }
  std::vector<uint32_t> point_patch;  ///< per point: its patch, or kNoPatch
  /// Per patch: the raw ground-truth ids of its points (any order); size() = number of patches.
  std::vector<std::vector<uint32_t>> patch_raw_labels;
  std::vector<std::pair<uint32_t, uint32_t>> patch_edges;  ///< spatially adjacent patch pairs
  size_t num_points() const { return point_patch.size(); }
  size_t num_patches() const { return patch_raw_labels.size(); }
};

/// kInvalidArgument naming the frame and the fault (sizes, a patch index out of range, a
/// non-finite feature) or "" style Ok.
Status ValidateTrainingFrame(const TrainingFrame& frame, size_t frame_index);

struct StepTime {
  std::string step;
  double seconds = 0.0;
};

/// How often the quantiser's word is the exact nearest centre (SPEC section 2, step 5).
struct QuantiserRecall {
  double recall = 1.0;  ///< share of the sampled points whose word is as near as the nearest centre
  size_t sampled = 0;   ///< training points compared with exact search
};

/// How well a vocabulary covers some points: the share of them farther than the radius tau from
/// the word the quantiser gives them. Leader-follower founds a word for every clustered point
/// farther than tau from all words (SPEC section 2, step 4), so the share is small on the points
/// the words were learned from (only the centres' drift to their points' mean leaves some beyond:
/// 0.5-2.7% on the demo city and KITTI) and grows with how unlike them the points are (33-47% for
/// one KITTI drive's points by another's words, 88% on the city where extending lost 12 points
/// of F0.5; bench/RESULTS.md "learn"): a drive whose points
/// lie beyond tau far more often than the training drive's is described by words that do not
/// fit it (its exemplars then blur together), and is better retrained on than added. A point the
/// quantiser gives another word than its nearest (1 - recall@1 of them) mostly counts too.
struct VocabularyCoverage {
  size_t points = 0;
  size_t beyond_radius = 0;  ///< points farther than tau from their word
  double tau = 0.0;          ///< the vocabulary's radius (LeaderFollowerConfig::tau)
  double share_beyond() const { return points == 0 ? 0.0 : double(beyond_radius) / double(points); }
  /// Most points beyond tau: the vocabulary fits these points poorly (`train --extend` and
  /// `label` then add a note). On the demo city, 87.6% beyond went with 12 points of F0.5 lost to
  /// training on both drives; a model's own training points give ~1-3%.
  bool MostlyBeyond() const { return share_beyond() > 0.5; }
  /// Counts `other`'s points too (the same vocabulary's).
  void Add(const VocabularyCoverage& other);
  /// "3.1% of 442101 points lie farther than tau 2.60 from their word".
  std::string ToString() const;
};

struct TrainingSummary {
  size_t frames = 0, points = 0, patches = 0, labelled_patches = 0;
  size_t vocabulary_points = 0;  ///< points the vocabulary was clustered from
  size_t vocabulary_size = 0;
  QuantiserRecall quantiser_recall;  ///< of the model's quantiser on its training points
  VocabularyCoverage coverage;       ///< of all training points (the unclustered ones too)
  std::vector<size_t> exemplars_per_class;
  size_t exemplar_candidates = 0;       ///< labelled patches of purity >= min_purity
  uint64_t max_exemplars_per_class = 0;  ///< the config's bound (0: none)
  ChowLiuStats tree;
  uint64_t spatial_edges = 0;
  std::vector<StepTime> times;
  /// Multi-line human-readable summary (vocabulary, exemplars per class, tree, times).
  std::string ToString(const std::vector<std::string>& class_names) const;
};

struct TrainingResult {
  TrainedModel model;
  TrainingSummary summary;
};

/// Progress messages ("vocabulary: 6512 words from 180000 points"), one per step.
using ProgressFn = std::function<void(std::string_view)>;

/// Learns everything: standardisation, vocabulary, quantiser, observations of every patch, the
/// Chow-Liu tree (all patches), exemplars (labelled patches with purity >= min_purity, at most
/// max_exemplars_per_class of a class: SampleExemplarCandidates), class
/// priors (labelled patch counts), spatial co-occurrence (edges between labelled patches).
/// kInvalidArgument for no frames, a bad frame, a feature-dimension mismatch, no exemplars, or
/// a bad config (the sensor and exemplars sections, ValidateSensorConfig and
/// ValidateExemplarConfig, checked first; the others by the steps that use them); errors of
/// the steps pass through.
Result<TrainingResult> Train(std::span<const TrainingFrame> frames, const io::ClassMap& class_map,
                             const LearnConfig& config, const ProgressFn& progress = {});

/// What ExtendModel added.
struct ExtensionSummary {
  size_t frames = 0, points = 0, patches = 0, labelled_patches = 0;
  std::vector<size_t> exemplars_added;      ///< per class
  std::vector<size_t> exemplars_per_class;  ///< per class, after the extension
  std::vector<size_t> candidates_per_class;  ///< the new frames' labelled patches of purity >= min_purity
  size_t exemplar_candidates = 0;            ///< their sum
  uint64_t max_exemplars_per_class = 0;      ///< the base model's bound (0: none)
  std::vector<double> priors_before, priors_after;
  uint64_t spatial_edges_added = 0;
  VocabularyCoverage coverage;  ///< of the new frames' points by the base's words
  /// Multi-line human-readable summary.
  std::string ToString(const std::vector<std::string>& class_names) const;
};

struct ExtensionResult {
  TrainedModel model;
  ExtensionSummary summary;
};

/// Whether ExtendModel can extend `base` with drives labelled under `class_map`: the model's own
/// classes in the same order (kInvalidArgument), and its labelled-patch counts (kUnsupported for a
/// version-2 file). `train --extend` asks before its front end runs.
Status CheckExtendable(const TrainedModel& base, const io::ClassMap& class_map);

/// The online class update of SPEC section 3 for whole drives: `base` with one two-level
/// exemplar appended per labelled patch of `frames` (purity >= the base's min_purity), the
/// frames' labelled patches added to the priors' counts and their edges between labelled
/// patches to the spatial co-occurrence. The standardiser, vocabulary, quantiser, Chow-Liu tree
/// and config stay the base's, so `frames` should come from the front end with the base's
/// settings (config.frontend). Priors, spatial counts and exemplar classes then equal those of
/// training on the base's drives and these together (the exemplars' words differ: Train would
/// learn another vocabulary). kInvalidArgument for a class map other than the base's (name and
/// classes), a frame that fails ValidateTrainingFrame or has another feature dimension, or no
/// new exemplar; kUnsupported for a base without labelled-patch counts (a version-2 file).
Result<ExtensionResult> ExtendModel(TrainedModel base, std::span<const TrainingFrame> frames,
                                    const io::ClassMap& class_map, const ProgressFn& progress = {});

/// Standardises and quantises a frame's raw features (num_points x dim): one word per point.
/// kInvalidArgument when the feature count is not a multiple of the model's dimension.
Result<std::vector<uint32_t>> QuantiseFeatures(const TrainedModel& model, std::span<const float> features);

/// VocabularyCoverage of every `stride`-th row (0, stride, 2 stride, ...) of raw `features`
/// (words.size() rows of the model's dimension) given `words`, the model's words for those rows
/// (QuantiseFeatures' or the labeller's): how unlike the model's training points a drive being
/// labelled is. O(rows / stride * dim). stride >= 1.
VocabularyCoverage SampledCoverage(const TrainedModel& model, std::span<const float> features,
                                   std::span<const uint32_t> words, size_t stride);

/// A classifier over the model's exemplars, priors and config.classifier.
Result<ExemplarClassifier> MakeClassifier(const TrainedModel& model);

/// Per-patch observations and posteriors of one frame. posteriors[p] has K entries (all zero
/// for a patch without points).
struct FramePosteriors {
  Observations observations;
  std::vector<std::vector<double>> posteriors;
};
Result<FramePosteriors> ClassifyFrame(const TrainedModel& model, const ExemplarClassifier& classifier,
                                      std::span<const float> features, std::span<const uint32_t> point_patch,
                                      size_t num_patches);

}  // namespace ul::learn

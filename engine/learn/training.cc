// engine/learn/training.cc
// Training orchestration and frame classification (SPEC sections 2-3, 5).
#include "engine/learn/training.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <numeric>
#include <random>
#include <sstream>

#include "engine/frontend/patches.h"
#include "engine/frontend/planes.h"
#include "engine/frontend/superpixels.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/training_points.h"
#include "engine/learn/vocabulary.h"

namespace ul::learn {
namespace {

class StepTimer {
 public:
  explicit StepTimer(std::vector<StepTime>* times) : times_(times) {}
  void Done(const std::string& step) {
    const auto now = std::chrono::steady_clock::now();
    times_->push_back({step, std::chrono::duration<double>(now - start_).count()});
    start_ = now;
  }

 private:
  std::vector<StepTime>* times_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// Class k's name for a summary line (its index when the names are missing).
std::string ClassLabel(const std::vector<std::string>& class_names, size_t k) {
  return k < class_names.size() ? class_names[k] : std::to_string(k);
}

// Every frame valid and of one feature dimension (frame 0's, or `dim` when non-zero); returns it.
Result<uint32_t> CheckFrames(std::span<const TrainingFrame> frames, uint32_t dim, const std::string& who) {
  if (frames.empty()) return Status(ErrorCode::kInvalidArgument, who + ": no training frames");
  const uint32_t d = dim != 0 ? dim : frames[0].feature_dim;
  for (size_t f = 0; f < frames.size(); ++f) {
    UL_RETURN_IF_ERROR(ValidateTrainingFrame(frames[f], f));
    if (frames[f].feature_dim != d) {
      return Status(ErrorCode::kInvalidArgument,
                    who + ": frame " + std::to_string(f) + " has feature dimension " +
                        std::to_string(frames[f].feature_dim) + (dim != 0 ? ", the model's is " : ", frame 0 has ") +
                        std::to_string(d));
    }
  }
  return d;
}

// What learning takes from the patches of `frames` (`words`: one per point, frame after frame):
// every patch's observation, the labelled patches per class (the priors' counts), the exemplars
// (labelled patches of purity >= min_purity, with points) and, into `spatial`, the edges between
// labelled patches (eq. 22). Train and ExtendModel both harvest this way, so that extending a
// model with a drive counts it as training on it would.
struct PatchHarvest {
  Observations obs;
  std::vector<uint32_t> exemplar_rows;  // into obs
  std::vector<uint16_t> exemplar_classes;
  std::vector<uint64_t> labelled_count;  // per class
  uint64_t labelled_total() const { return std::accumulate(labelled_count.begin(), labelled_count.end(), uint64_t{0}); }
};

Result<PatchHarvest> HarvestPatches(std::span<const TrainingFrame> frames, std::span<const uint32_t> words,
                                    uint32_t num_words, const io::ClassMap& class_map, double min_purity,
                                    SpatialCooccurrence* spatial) {
  PatchHarvest h;
  h.obs.num_words = num_words;
  h.labelled_count.assign(static_cast<size_t>(class_map.num_classes()), 0);
  size_t point_base = 0;
  for (const auto& f : frames) {
    const std::span<const uint32_t> frame_words = words.subspan(point_base, f.num_points());
    const Observations frame_obs = ObservationsFromPointWords(frame_words, f.point_patch, f.num_patches(), num_words);
    const size_t row_base = h.obs.size();
    std::vector<int32_t> frame_labels(f.num_patches(), -1);
    for (size_t p = 0; p < f.num_patches(); ++p) {
      const auto row = frame_obs.row(p);
      h.obs.words.insert(h.obs.words.end(), row.begin(), row.end());
      h.obs.offsets.push_back(h.obs.words.size());
      const PatchLabel label = LabelPatch(f.patch_raw_labels[p], class_map);
      // A patch without laser points has no observation to learn from.
      if (label.majority < 0 || row.empty()) continue;
      frame_labels[p] = label.majority;
      ++h.labelled_count[static_cast<size_t>(label.majority)];
      if (label.purity >= min_purity) {
        h.exemplar_rows.push_back(static_cast<uint32_t>(row_base + p));
        h.exemplar_classes.push_back(static_cast<uint16_t>(label.majority));
      }
    }
    UL_RETURN_IF_ERROR(spatial->Add(f.patch_edges, frame_labels));
    point_base += f.num_points();
  }
  return h;
}

// Appends the harvest's exemplar candidates that SampleExemplarCandidates keeps with `room` per
// class (RoomUnderBound).
Status AppendSampledExemplars(const PatchHarvest& harvest, std::span<const uint64_t> room, uint64_t seed, size_t K,
                              kernels::ExemplarSet* set) {
  const std::vector<uint32_t> kept = SampleExemplarCandidates(harvest.exemplar_classes, room, seed);
  std::vector<uint32_t> rows(kept.size());
  std::vector<uint16_t> classes(kept.size());
  for (size_t i = 0; i < kept.size(); ++i) {
    rows[i] = harvest.exemplar_rows[kept[i]];
    classes[i] = harvest.exemplar_classes[kept[i]];
  }
  return AppendExemplars(set, harvest.obs, rows, classes, K);
}

// "0.7": a purity as the config file spells it.
std::string PurityText(double purity) {
  std::ostringstream s;
  s << purity;
  return s.str();
}

// "; at most 5000 a class by exemplars.max_per_class", or "" for no bound.
std::string CapNote(uint64_t max_per_class) {
  if (max_per_class == 0) return "";
  return "; at most " + std::to_string(max_per_class) + " a class by exemplars.max_per_class";
}

// Recall@1 of the quantiser's words against exact search (SPEC section 2, step 5), on up to
// kRecallSample of the standardised `points` drawn with a fixed seed. A word counts as right when
// it is as near as the exact one (so ties count either way); the seeded kind's words were found
// in scan order, as every frame's are.
constexpr size_t kRecallSample = 2000;

// Squared L2 distance, in double, of standardised point `x` to word `word`'s centre.
double SquaredDistanceToWord(const Vocabulary& vocabulary, const float* x, uint32_t word) {
  const float* c = vocabulary.centres.data() + size_t{word} * vocabulary.dim;
  double sum = 0.0;
  for (size_t k = 0; k < vocabulary.dim; ++k) {
    const double diff = double(x[k]) - double(c[k]);
    sum += diff * diff;
  }
  return sum;
}

Result<QuantiserRecall> MeasureRecall(const Vocabulary& vocabulary, const TrainingPoints& points,
                                      const Standardiser& standardiser, std::span<const uint32_t> words,
                                      uint64_t seed) {
  QuantiserRecall recall;
  const size_t n = points.size();
  recall.sampled = std::min(n, kRecallSample);
  if (recall.sampled == 0) return recall;
  const size_t d = vocabulary.dim;
  std::mt19937_64 rng(seed ^ 0xA5A5A5A5ull);
  std::vector<size_t> rows(recall.sampled);
  for (size_t i = 0; i < recall.sampled; ++i) rows[i] = n <= kRecallSample ? i : static_cast<size_t>(rng() % n);
  const std::vector<float> sample = GatherStandardised(points, rows, standardiser);
  QuantiserConfig flat;
  flat.kind = QuantiserKind::kFlat;
  UL_ASSIGN_OR_RETURN(const Quantiser exact, Quantiser::Build(vocabulary, flat));
  std::vector<uint32_t> exact_words(recall.sampled);
  exact.Assign(sample.data(), recall.sampled, exact_words.data());
  const auto distance2 = [&](const float* q, uint32_t w) { return SquaredDistanceToWord(vocabulary, q, w); };
  size_t right = 0;
  for (size_t i = 0; i < recall.sampled; ++i) {
    const float* q = sample.data() + i * d;
    const uint32_t got = words[rows[i]];
    right += got == exact_words[i] || distance2(q, got) <= distance2(q, exact_words[i]) * (1.0 + 1e-6);
  }
  recall.recall = static_cast<double>(right) / static_cast<double>(recall.sampled);
  return recall;
}

// Whether standardised point `x` lies farther than the radius (tau2 = tau^2) from `word`'s centre.
bool BeyondRadius(const Vocabulary& vocabulary, double tau2, const float* x, uint32_t word) {
  return SquaredDistanceToWord(vocabulary, x, word) > tau2;
}

// Adds `n` standardised row-major points given `words` by the quantiser to `coverage` (radius
// coverage->tau): the distance to the given word, not to the nearest (the word `label` would
// use; recall@1 says how often they differ). O(n * dim).
void AddCoverage(const Vocabulary& vocabulary, const float* x, size_t n, const uint32_t* words,
                 VocabularyCoverage* coverage) {
  const double tau2 = coverage->tau * coverage->tau;
  coverage->points += n;
  for (size_t i = 0; i < n; ++i) {
    coverage->beyond_radius += BeyondRadius(vocabulary, tau2, x + i * vocabulary.dim, words[i]);
  }
}

}  // namespace

Status ValidateTrainingFrame(const TrainingFrame& f, size_t index) {
  const std::string where = "training frame " + std::to_string(index) + ": ";
  if (f.feature_dim == 0) return Status(ErrorCode::kInvalidArgument, where + "feature_dim is 0");
  const std::span<const float> features = f.feature_values();
  if (features.size() != f.point_patch.size() * f.feature_dim) {
    return Status(ErrorCode::kInvalidArgument, where + std::to_string(features.size()) + " feature values for " +
                                                   std::to_string(f.point_patch.size()) + " points of dimension " +
                                                   std::to_string(f.feature_dim));
  }
  for (size_t i = 0; i < f.point_patch.size(); ++i) {
    if (f.point_patch[i] != kNoPatch && f.point_patch[i] >= f.num_patches()) {
      return Status(ErrorCode::kInvalidArgument, where + "point " + std::to_string(i) + " has patch " +
                                                     std::to_string(f.point_patch[i]) + " but there are " +
                                                     std::to_string(f.num_patches()) + " patches");
    }
  }
  for (float v : features) {
    if (!std::isfinite(v)) return Status(ErrorCode::kInvalidArgument, where + "a feature value is not finite");
  }
  for (const auto& [a, b] : f.patch_edges) {
    if (a >= f.num_patches() || b >= f.num_patches()) {
      return Status(ErrorCode::kInvalidArgument, where + "edge (" + std::to_string(a) + ", " + std::to_string(b) +
                                                     ") names a patch >= " + std::to_string(f.num_patches()));
    }
  }
  return Status::Ok();
}

std::string VocabularyCoverage::ToString() const {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * share_beyond() << "% of " << points
    << " points lie farther than tau " << std::setprecision(2) << tau << " from their word";
  return s.str();
}

std::string TrainingSummary::ToString(const std::vector<std::string>& class_names) const {
  std::ostringstream s;
  s << "frames " << frames << ", points " << points << ", patches " << patches << " (" << labelled_patches
    << " labelled)\n";
  s << "vocabulary: " << vocabulary_size << " words from " << vocabulary_points << " points; quantiser recall@1 "
    << quantiser_recall.recall << " against exact search (" << quantiser_recall.sampled << " sampled points)\n";
  s << "coverage: " << coverage.ToString() << "\n";
  s << "exemplars per class:";
  size_t exemplars = 0;
  for (size_t k = 0; k < exemplars_per_class.size(); ++k) {
    s << " " << ClassLabel(class_names, k) << "=" << exemplars_per_class[k];
    exemplars += exemplars_per_class[k];
  }
  s << " (" << exemplars << " of " << exemplar_candidates << " candidates" << CapNote(max_exemplars_per_class) << ")";
  s << "\nChow-Liu tree: " << tree.num_words << " words (" << tree.unseen_words << " unseen), "
    << tree.num_observations << " observations, total MI " << tree.total_mi_nats << " nats, depth " << tree.depth
    << ", leaves " << tree.leaves << ", max children " << tree.max_children << "\n";
  s << "spatial co-occurrence: " << spatial_edges << " labelled edges\n";
  s << "time per step:";
  for (const auto& t : times) s << " " << t.step << "=" << t.seconds << "s";
  s << "\n";
  return s.str();
}

VocabularyCoverage SampledCoverage(const TrainedModel& model, std::span<const float> features,
                                   std::span<const uint32_t> words, size_t stride) {
  UL_CHECK(stride >= 1 && features.size() == words.size() * model.standardiser.dim());
  const size_t d = model.standardiser.dim();
  VocabularyCoverage coverage;
  coverage.tau = model.config.vocabulary.tau;
  std::vector<float> row(d);
  for (size_t i = 0; i < words.size(); i += stride) {
    std::copy_n(features.begin() + static_cast<std::ptrdiff_t>(i * d), d, row.begin());
    model.standardiser.Apply(row.data(), 1);
    ++coverage.points;
    coverage.beyond_radius += BeyondRadius(model.vocabulary, coverage.tau * coverage.tau, row.data(), words[i]);
  }
  return coverage;
}

void VocabularyCoverage::Add(const VocabularyCoverage& other) {
  points += other.points;
  beyond_radius += other.beyond_radius;
  if (other.points > 0) tau = other.tau;
}

Result<std::vector<uint32_t>> QuantiseFeatures(const TrainedModel& model, std::span<const float> features) {
  const size_t d = model.standardiser.dim();
  if (d == 0 || features.size() % d != 0) {
    return Status(ErrorCode::kInvalidArgument, "QuantiseFeatures: " + std::to_string(features.size()) +
                                                   " values are not a multiple of the model's feature dimension " +
                                                   std::to_string(d));
  }
  const size_t n = features.size() / d;
  std::vector<float> x(features.begin(), features.end());
  model.standardiser.Apply(x.data(), n);
  std::vector<uint32_t> words(n);
  model.quantiser.Assign(x.data(), n, words.data());
  return words;
}

Result<ExemplarClassifier> MakeClassifier(const TrainedModel& model) {
  return ExemplarClassifier::Create(model.exemplar_model, model.class_priors, model.config.classifier);
}

Result<FramePosteriors> ClassifyFrame(const TrainedModel& model, const ExemplarClassifier& classifier,
                                      std::span<const float> features, std::span<const uint32_t> point_patch,
                                      size_t num_patches) {
  UL_ASSIGN_OR_RETURN(std::vector<uint32_t> words, QuantiseFeatures(model, features));
  if (words.size() != point_patch.size()) {
    return Status(ErrorCode::kInvalidArgument, "ClassifyFrame: " + std::to_string(words.size()) +
                                                   " feature vectors but " + std::to_string(point_patch.size()) +
                                                   " patch indices");
  }
  FramePosteriors out;
  out.observations = ObservationsFromPointWords(words, point_patch, num_patches,
                                                static_cast<uint32_t>(model.vocabulary.size()));
  out.posteriors.resize(num_patches);
  for (size_t p = 0; p < num_patches; ++p) {
    if (out.observations.row(p).empty()) {
      out.posteriors[p].assign(classifier.num_classes(), 0.0);
      continue;
    }
    UL_ASSIGN_OR_RETURN(out.posteriors[p], classifier.Posterior(out.observations.row(p)));
  }
  return out;
}

Result<TrainingResult> Train(std::span<const TrainingFrame> frames, const io::ClassMap& class_map,
                             const LearnConfig& config, const ProgressFn& progress) {
  auto say = [&](const std::string& msg) {
    if (progress) progress(msg);
  };
  // Every section before any work: a bad setting then fails at once, not after the vocabulary's
  // clustering, and never reaches a model file (the front-end and classifier sections are used
  // only when the model labels).
  for (const std::optional<frontend::ConfigProblem>& problem :
       {ValidateSensorConfig(config.sensor), ValidateExemplarConfig(config.min_purity),
        frontend::ValidateSuperpixelConfig(config.frontend.superpixels),
        frontend::ValidatePlaneConfig(config.frontend.planes), frontend::ValidatePatchConfig(config.frontend.patches),
        ValidateLeaderFollowerConfig(config.vocabulary), ValidateQuantiserConfig(config.quantiser),
        ValidateChowLiuConfig(config.chow_liu), ValidateClassifierConfig(config.classifier)}) {
    UL_RETURN_IF_ERROR(frontend::ConfigProblemStatus("Train", problem));
  }
  const auto K = static_cast<size_t>(class_map.num_classes());
  if (K == 0) return Status(ErrorCode::kInvalidArgument, "Train: the class map has no classes");
  UL_ASSIGN_OR_RETURN(const uint32_t d, CheckFrames(frames, 0, "Train"));
  TrainingResult result;
  TrainingSummary& sum = result.summary;
  TrainedModel& model = result.model;
  model.config = config;
  model.class_map_name = class_map.name();
  for (size_t k = 0; k < K; ++k) model.class_names.push_back(class_map.class_name(static_cast<int>(k)));
  StepTimer timer(&sum.times);
  sum.frames = frames.size();

  // The features stay in their frames, held once: each step reads the rows there, one or a
  // chunk at a time (a concatenated copy would double train's peak memory).
  const TrainingPoints points(frames, d);
  const size_t n = points.size();
  sum.points = n;
  if (n == 0) return Status(ErrorCode::kInvalidArgument, "Train: the training frames hold no points");
  UL_ASSIGN_OR_RETURN(model.standardiser, FitStandardiser(points.parts(), d));
  timer.Done("standardise");

  // Vocabulary from all points, or a seeded sample of them.
  std::vector<float> vocab_x;
  if (config.max_training_points > 0 && config.max_training_points < n) {
    vocab_x = GatherStandardised(
        points, SampleRowIndices(n, config.max_training_points, config.vocabulary.seed + 0x9E3779B97F4A7C15ull),
        model.standardiser);
  } else {
    // LeaderFollower takes one array: all points then are copied (max_training_points 0, or a
    // drive smaller than it).
    vocab_x.resize(n * d);
    points.CopyRows(0, n, vocab_x.data());
    model.standardiser.Apply(vocab_x.data(), n);
  }
  const size_t vocab_n = vocab_x.size() / d;
  UL_ASSIGN_OR_RETURN(model.vocabulary, LeaderFollower(vocab_x.data(), vocab_n, d, config.vocabulary));
  std::vector<float>().swap(vocab_x);  // freed before the words are made
  sum.vocabulary_points = vocab_n;
  sum.vocabulary_size = model.vocabulary.size();
  timer.Done("vocabulary");
  say("vocabulary: " + std::to_string(sum.vocabulary_size) + " words from " + std::to_string(vocab_n) +
      " points (tau " + std::to_string(config.vocabulary.tau) + ")");

  // Words and the coverage of all points in one pass over the features.
  UL_ASSIGN_OR_RETURN(model.quantiser, Quantiser::Build(model.vocabulary, config.quantiser));
  sum.coverage.tau = config.vocabulary.tau;
  const std::vector<uint32_t> words = QuantiseTrainingPoints(
      points, model.standardiser, model.quantiser, kQuantiseChunkRows,
      [&](size_t, const float* standardised, size_t rows, const uint32_t* chunk_words) {
        AddCoverage(model.vocabulary, standardised, rows, chunk_words, &sum.coverage);
      });
  timer.Done("quantise");
  UL_ASSIGN_OR_RETURN(sum.quantiser_recall,
                      MeasureRecall(model.vocabulary, points, model.standardiser, words, config.vocabulary.seed));
  timer.Done("recall");
  say(std::string("quantised ") + std::to_string(n) + " points (" + QuantiserKindName(config.quantiser.kind) +
      "): recall@1 " + std::to_string(sum.quantiser_recall.recall) + " against exact search on " +
      std::to_string(sum.quantiser_recall.sampled) + " sampled points");

  // Observations and labels of every patch, frame after frame.
  const auto V = static_cast<uint32_t>(model.vocabulary.size());
  model.spatial.num_classes = static_cast<uint32_t>(K);
  UL_ASSIGN_OR_RETURN(PatchHarvest harvest,
                      HarvestPatches(frames, words, V, class_map, config.min_purity, &model.spatial));
  const Observations& obs = harvest.obs;
  sum.patches = obs.size();
  sum.labelled_patches = harvest.labelled_total();
  sum.spatial_edges = model.spatial.edges;
  timer.Done("observations");

  UL_ASSIGN_OR_RETURN(model.exemplar_model.tree, LearnChowLiuTree(obs, config.chow_liu, &sum.tree));
  model.training_observations = obs.size();
  timer.Done("chow_liu");
  say("Chow-Liu tree over " + std::to_string(V) + " words from " + std::to_string(obs.size()) + " observations");

  if (harvest.exemplar_rows.empty()) {
    return Status(ErrorCode::kInvalidArgument,
                  "Train: no labelled patch reaches purity " + std::to_string(config.min_purity) + "; no exemplars");
  }
  model.exemplar_model.sensor = config.sensor;
  model.exemplar_model.exemplars = MakeExemplarSet(model.exemplar_model.tree, config.sensor);
  sum.exemplar_candidates = harvest.exemplar_rows.size();
  sum.max_exemplars_per_class = config.max_exemplars_per_class;
  const std::vector<uint64_t> room = RoomUnderBound(config.max_exemplars_per_class, std::vector<size_t>(K, 0));
  UL_RETURN_IF_ERROR(AppendSampledExemplars(harvest, room, config.exemplar_seed, K, &model.exemplar_model.exemplars));
  sum.exemplars_per_class = ExemplarsPerClass(model.exemplar_model.exemplars, K);
  model.labelled_patches = harvest.labelled_count;
  model.class_priors = PriorsFromLabelledPatches(model.labelled_patches);
  timer.Done("exemplars");
  say("exemplars: " + std::to_string(model.exemplar_model.exemplars.num_exemplars()) + " of " +
      std::to_string(sum.exemplar_candidates) + " candidates (labelled patches of purity >= " +
      PurityText(config.min_purity) + ")" + CapNote(config.max_exemplars_per_class));
  return result;
}

std::string ExtensionSummary::ToString(const std::vector<std::string>& class_names) const {
  std::ostringstream s;
  s << "frames " << frames << ", points " << points << ", patches " << patches << " (" << labelled_patches
    << " labelled)\n";
  s << "exemplars added:";
  size_t added = 0, total = 0;
  for (size_t k = 0; k < exemplars_added.size(); ++k) {
    s << " " << ClassLabel(class_names, k) << "=+" << exemplars_added[k];
    added += exemplars_added[k];
    total += exemplars_per_class[k];
  }
  s << " (" << added << " of " << exemplar_candidates << " candidates; " << total << " in all"
    << CapNote(max_exemplars_per_class) << ")\n";
  s << "class priors:";
  for (size_t k = 0; k < priors_after.size(); ++k) {
    s << " " << ClassLabel(class_names, k) << " " << priors_before[k] << " -> "
      << priors_after[k];
  }
  s << "\nspatial co-occurrence: +" << spatial_edges_added << " labelled edges\n";
  s << "coverage by the model's words: " << coverage.ToString() << "\n";
  std::string full;
  for (size_t k = 0; max_exemplars_per_class != 0 && k < exemplars_per_class.size(); ++k) {
    if (exemplars_per_class[k] >= max_exemplars_per_class && candidates_per_class[k] > exemplars_added[k]) {
      full += (full.empty() ? "" : ", ") + ClassLabel(class_names, k);
    }
  }
  if (!full.empty()) {
    s << "note: " << full << " reached the model's " << max_exemplars_per_class
      << " exemplars a class and kept only some of the new patches; retraining on all drives samples them "
         "all alike\n";
  }
  if (coverage.MostlyBeyond()) {
    s << "note: most new points are farther than tau from their word (a model's own training points: ~1-3%): "
         "its vocabulary fits this drive poorly, and training on all drives may label better\n";
  }
  return s.str();
}

Status CheckExtendable(const TrainedModel& base, const io::ClassMap& class_map) {
  const auto K = static_cast<size_t>(class_map.num_classes());
  bool same_classes = class_map.name() == base.class_map_name && K == base.class_names.size();
  for (size_t k = 0; same_classes && k < K; ++k) same_classes = class_map.class_name(static_cast<int>(k)) == base.class_names[k];
  if (!same_classes) {
    return Status(ErrorCode::kInvalidArgument, "ExtendModel: the class map '" + class_map.name() +
                                                   "' is not the model's ('" + base.class_map_name +
                                                   "', the same classes in the same order)");
  }
  if (base.labelled_patches.size() != K) {
    return Status(ErrorCode::kUnsupported,
                  "ExtendModel: the model has no labelled-patch counts (a version-2 model file); retrain it with "
                  "`urbanlabel train` to extend it");
  }
  return Status::Ok();
}

Result<ExtensionResult> ExtendModel(TrainedModel base, std::span<const TrainingFrame> frames,
                                    const io::ClassMap& class_map, const ProgressFn& progress) {
  UL_RETURN_IF_ERROR(CheckExtendable(base, class_map));
  const auto K = static_cast<size_t>(class_map.num_classes());
  if (const auto checked = CheckFrames(frames, static_cast<uint32_t>(base.standardiser.dim()), "ExtendModel");
      !checked.ok()) {
    return checked.status();
  }
  ExtensionResult result;
  ExtensionSummary& sum = result.summary;
  sum.frames = frames.size();
  // Words by the model's own standardiser and quantiser, frame by frame as `label` finds them.
  std::vector<uint32_t> words;
  for (const auto& f : frames) {
    UL_ASSIGN_OR_RETURN(const std::vector<uint32_t> frame_words, QuantiseFeatures(base, f.feature_values()));
    sum.coverage.Add(SampledCoverage(base, f.feature_values(), frame_words, 1));
    words.insert(words.end(), frame_words.begin(), frame_words.end());
  }
  sum.points = words.size();
  const uint64_t edges_before = base.spatial.edges;
  UL_ASSIGN_OR_RETURN(const PatchHarvest harvest,
                      HarvestPatches(frames, words, static_cast<uint32_t>(base.vocabulary.size()), class_map,
                                     base.config.min_purity, &base.spatial));
  sum.patches = harvest.obs.size();
  sum.labelled_patches = harvest.labelled_total();
  sum.spatial_edges_added = base.spatial.edges - edges_before;
  if (harvest.exemplar_rows.empty()) {
    return Status(ErrorCode::kInvalidArgument,
                  "ExtendModel: no labelled patch of the new frames reaches purity " +
                      std::to_string(base.config.min_purity) + "; nothing to add");
  }
  const std::vector<size_t> before = ExemplarsPerClass(base.exemplar_model.exemplars, K);
  const size_t before_total = base.exemplar_model.exemplars.num_exemplars();
  // The base's bound on a class's exemplars holds for the extended model too: a class that
  // reached it takes no more (ExtensionSummary notes it: retraining on all drives samples anew).
  const uint64_t cap = base.config.max_exemplars_per_class;
  const std::vector<uint64_t> room = RoomUnderBound(cap, before);
  sum.exemplar_candidates = harvest.exemplar_rows.size();
  sum.candidates_per_class.assign(K, 0);
  for (const uint16_t k : harvest.exemplar_classes) ++sum.candidates_per_class[k];
  sum.max_exemplars_per_class = cap;
  UL_RETURN_IF_ERROR(
      AppendSampledExemplars(harvest, room, base.config.exemplar_seed, K, &base.exemplar_model.exemplars));
  sum.exemplars_per_class = ExemplarsPerClass(base.exemplar_model.exemplars, K);
  sum.exemplars_added.resize(K);
  for (size_t k = 0; k < K; ++k) sum.exemplars_added[k] = sum.exemplars_per_class[k] - before[k];
  sum.priors_before = base.class_priors;
  for (size_t k = 0; k < K; ++k) base.labelled_patches[k] += harvest.labelled_count[k];
  base.class_priors = PriorsFromLabelledPatches(base.labelled_patches);
  sum.priors_after = base.class_priors;
  if (progress) {
    progress("exemplars: +" + std::to_string(base.exemplar_model.exemplars.num_exemplars() - before_total) +
             " of " + std::to_string(sum.exemplar_candidates) + " candidates from " +
             std::to_string(sum.labelled_patches) + " labelled patches of " + std::to_string(frames.size()) +
             " frames" + CapNote(cap));
  }
  result.model = std::move(base);
  return result;
}

}  // namespace ul::learn

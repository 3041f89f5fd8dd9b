// engine/learn/config.h
// Everything `urbanlabel train` learns with, as one JSON document (nlohmann): the front end
// (superpixels, planes, patches), vocabulary, quantiser, Chow-Liu, sensor model, exemplar
// selection and classifier settings. Defaults are the paper's where it gives one (TP 0.35, FP 0,
// bail-out epsilon 1e-6); the model file stores the config it was trained with, and every
// command that runs the front end for a model (label, tune, classify) takes it from there, so
// the patches a model labels are cut the way its exemplars were.
#pragma once

#include <string>
#include <string_view>

#include "engine/frontend/frontend.h"
#include "engine/learn/chow_liu.h"
#include "engine/learn/classifier.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/vocabulary.h"
#include "engine/status.h"
#include "kernels/exemplar_model.h"

namespace ul::learn {

/// JSON layout (every key optional; unknown keys are an error so typos do not pass silently):
/// {
///   "superpixels": {"sigma": 0.8, "k": 400, "min_size": 80, "weight_drop_bits": 9},
///   "planes": {"cell_size_m": 0.75, "min_cell_points": 6, "max_iterations": 40,
///              "max_scoring_points": 48, "noise_sigma_m": 0.03, "min_inlier_fraction": 0.6,
///              "max_rms_m": 0.05, "merge_angle_deg": 10, "merge_offset_m": 0.1, "seed": 1},
///   "patches": {"min_points": 5},
///   "vocabulary": {"tau": 2.6, "learning_rate": 0.0, "seed": 1, "batch_size": 256,
///                  "max_words": 0, "max_training_points": 60000},
///   "quantiser": {"kind": "seeded" | "flat" | "hnsw" | "ivf", "hnsw_m": 16,
///                 "hnsw_ef_construction": 40, "hnsw_ef_search": 16, "ivf_nlist": 0 (= 2 sqrt(V)),
///                 "ivf_nprobe": 1, "seed": 1234, "seeded_neighbours": 64},
///   "chow_liu": {"smoothing": 1.0},
///   "sensor": {"true_positive": 0.35, "false_positive": 0.0},
///   "exemplars": {"min_purity": 0.7, "max_per_class": 10000, "seed": 1},
///   "classifier": {"kernel": "sparse_exact", "bailout_epsilon": 1e-6, "hoeffding": false,
///                  "block_words": 0}
/// }
struct LearnConfig {
  /// The front end (engine/frontend: superpixels.h, planes.h, patches.h document each key).
  /// Models trained before it was configurable store no such sections and get these defaults,
  /// which is what they were trained with.
  frontend::FrontendConfig frontend;
  LeaderFollowerConfig vocabulary;
  /// Points drawn (seeded, without replacement) for the vocabulary; 0: all training points.
  /// The default bounds the clustering time (about 40 s on the loaded 2-core host for 60,000
  /// KITTI points); the paper does not say how many points it clustered.
  uint64_t max_training_points = 60000;
  QuantiserConfig quantiser;
  ChowLiuConfig chow_liu;
  kernels::SensorModel sensor;  ///< paper: TP 0.35, FP 0
  /// A labelled patch becomes an exemplar when its majority class (not ignore) covers at least
  /// this share of its points.
  double min_purity = 0.7;
  /// At most this many exemplars of a class (a seeded uniform sample of its candidates; 0: all).
  /// Every kernel's cost and the model's size grow with the exemplars (sparse_exact's
  /// corrections and its index build with E, the dense levels E x V bytes in memory): a whole
  /// KITTI sequence has ~2M candidates, ~10 GB of levels. The default keeps every candidate of
  /// the demo city and of the KITTI frames, and on a 300-frame city (108k candidates) it labels as
  /// well as all of them with half the exemplars (bench/RESULTS.md "learn": accuracy against the
  /// bound, 500 to all). Models stored before the key existed load with 0 (they kept all).
  uint64_t max_exemplars_per_class = 10000;
  uint64_t exemplar_seed = 1;  ///< the sample's seed
  ClassifierConfig classifier;
};

/// Parses a config document. kInvalidArgument naming the key for a wrong type, an unknown key
/// or a value out of range; kCorruptData for malformed JSON.
/// Keys the document leaves out keep their values in `defaults`.
Result<LearnConfig> ParseLearnConfig(std::string_view json, const LearnConfig& defaults = LearnConfig{});
/// Reads and parses a config file (errors name the file).
Result<LearnConfig> LoadLearnConfig(const std::string& path);
/// The full document with every key, pretty-printed; ParseLearnConfig(ToJson(c)) == c.
std::string LearnConfigToJson(const LearnConfig& config);

}  // namespace ul::learn

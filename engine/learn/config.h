// engine/learn/config.h
// Everything `urbanlabel train` learns with, as one JSON document (nlohmann): vocabulary,
// quantiser, Chow-Liu, sensor model, exemplar selection and classifier settings. Defaults are the
// paper's where it gives one (TP 0.35, FP 0, bail-out epsilon 1e-6); the model file stores the
// config it was trained with.
#pragma once

#include <string>
#include <string_view>

#include "engine/learn/chow_liu.h"
#include "engine/learn/classifier.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/vocabulary.h"
#include "engine/status.h"
#include "kernels/exemplar_model.h"

namespace ul::learn {

/// JSON layout (every key optional; unknown keys are an error so typos do not pass silently):
/// {
///   "vocabulary": {"tau": 2.6, "learning_rate": 0.0, "seed": 1, "batch_size": 256,
///                  "max_words": 0, "max_training_points": 60000},
///   "quantiser": {"kind": "seeded" | "flat" | "hnsw" | "ivf", "hnsw_m": 16,
///                 "hnsw_ef_construction": 40, "hnsw_ef_search": 16, "ivf_nlist": 0 (= 2 sqrt(V)),
///                 "ivf_nprobe": 1, "seed": 1234, "seeded_neighbours": 64},
///   "chow_liu": {"smoothing": 1.0},
///   "sensor": {"true_positive": 0.35, "false_positive": 0.0},
///   "exemplars": {"min_purity": 0.7},
///   "classifier": {"kernel": "sparse_exact", "bailout_epsilon": 1e-6, "hoeffding": false,
///                  "block_words": 0}
/// }
struct LearnConfig {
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
  ClassifierConfig classifier;
};

/// Parses a config document. kInvalidArgument naming the key for a wrong type, an unknown key
/// or a value out of range; kCorruptData for malformed JSON.
Result<LearnConfig> ParseLearnConfig(std::string_view json);
/// Reads and parses a config file (errors name the file).
Result<LearnConfig> LoadLearnConfig(const std::string& path);
/// The full document with every key, pretty-printed; ParseLearnConfig(ToJson(c)) == c.
std::string LearnConfigToJson(const LearnConfig& config);

}  // namespace ul::learn

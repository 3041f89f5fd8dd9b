// engine/learn/synthetic_data.h
// Seeded synthetic inputs for the learning stage's tests and benchmarks: clustered feature
// vectors, bags of words with co-occurrence structure, and labelled training frames whose
// classes differ in which feature clusters their patches draw from.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/learn/observations.h"
#include "engine/learn/patch_labels.h"
#include "engine/learn/training.h"

namespace ul::learn {

/// `n` vectors of `dim` floats from a mixture of `clusters` Gaussians (centres uniform in
/// [-3, 3]^dim, per-cluster spread in [0.5, 1.5] * spread). Deterministic for a seed.
std::vector<float> ClusteredFeatures(size_t n, size_t dim, size_t clusters, float spread, uint64_t seed);

/// `n` observations over `num_words` words: each picks one of `topics` latent topics (a random
/// set of 3 * mean_words words) and keeps each topic word with probability 1/3, plus a few
/// uniformly random words. Rows sorted and unique.
Observations TopicObservations(size_t n, uint32_t num_words, size_t topics, size_t mean_words, uint64_t seed);

/// Class map "synthetic" with classes "c0".."c{K-1}", raw id k + 1 -> class k (0 is ignore).
io::ClassMap SyntheticClassMap(size_t num_classes);

/// Labelled frames: each class owns `clusters_per_class` feature clusters (35-d); a patch of
/// class k holds `points_per_patch` points drawn from 3 of its class's clusters, its raw labels
/// are k + 1 except a share `label_noise` of ignore (0). Patches of a frame form a chain of
/// spatial edges. Class k has weight k + 1 in the patch class draw (unequal priors).
std::vector<TrainingFrame> SyntheticTrainingFrames(size_t num_frames, size_t patches_per_frame, size_t num_classes,
                                                   size_t clusters_per_class, size_t points_per_patch,
                                                   float label_noise, uint64_t seed);

}  // namespace ul::learn

// kernels/random_model.h
// Random but realistic exemplar models for the likelihood-kernel tests and benchmarks (SPEC
// sections 3-4): a random Chow-Liu tree whose tables are estimated from the generated exemplars,
// clustered exemplars (so a few lie near any observation and the bail-out has a clear best), and
// sparse observations drawn near a cluster.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "kernels/exemplar_model.h"

namespace ul::kernels {

struct RandomModelOptions {
  uint32_t num_words = 6500;      ///< V >= 1
  uint32_t num_exemplars = 1055;  ///< E >= 1
  uint32_t num_levels = 2;        ///< L in 1..16 (2: single-observation exemplars)
  uint32_t num_classes = 7;       ///< K >= 1
  uint32_t cluster_size = 5;      ///< exemplars per cluster (training patches of one place)
  uint32_t min_words = 20;        ///< words per prototype / observation, clamped to V
  uint32_t max_words = 60;
  float true_positive = 0.35f;
  float false_positive = 0.0f;
  uint64_t seed = 1;
};

/// A valid model (ValidateExemplarModel() == ""). Generator: every class owns a pool of words
/// (a random subtree-biased subset of the vocabulary); every cluster has a prototype of
/// min..max words, 80% from its class pool, closed under "add a child of a chosen word" with
/// probability 0.3 so the tree has real correlations; each exemplar keeps each prototype word
/// with probability 0.8 and adds a few random words. Marginals and conditionals are the
/// (smoothed) frequencies over the exemplars; existence levels follow eq. (10): level 0 =
/// pi(0), top level = pi(1), intermediate levels interpolate (online-updated exemplars).
ExemplarModel RandomExemplarModel(const RandomModelOptions& options);

/// One observation near a random cluster of `model` (generated with the same options): each
/// prototype word kept with probability 0.7 plus ~20% noise words; sorted ascending, unique.
/// Deterministic in (options.seed, index).
std::vector<uint32_t> RandomObservation(const ExemplarModel& model,
                                        const RandomModelOptions& options, uint64_t index);

}  // namespace ul::kernels

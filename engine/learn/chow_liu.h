// engine/learn/chow_liu.h
// The Chow-Liu tree over word occurrences (SPEC section 2, step 7; paper Sect. 5.4; Chow & Liu
// 1968): mutual information of every word pair from sparse co-occurrence counts, maximum
// spanning tree by dense Prim, smoothed marginals and conditionals.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/learn/observations.h"
#include "engine/status.h"
#include "kernels/exemplar_model.h"

namespace ul::learn {

struct ChowLiuConfig {
  /// Additive (Laplace) smoothing of the tables: p(z_q = 1) = (n_q + a) / (N + 2a), likewise
  /// the conditionals, so no probability is 0 or 1. The paper gives no value; a > 0 required.
  double smoothing = 1.0;
};

/// The first setting of `config` outside its range (smoothing finite and > 0), named by its
/// config key; nullopt when in range. LearnChowLiuTree and the learn config parser ("chow_liu"
/// section) both check with it.
std::optional<frontend::ConfigProblem> ValidateChowLiuConfig(const ChowLiuConfig& config);

struct ChowLiuStats {
  size_t num_observations = 0;
  size_t num_words = 0;
  size_t unseen_words = 0;     ///< words in no observation
  double total_mi_nats = 0.0;  ///< sum of the tree edges' mutual information
  size_t depth = 0;            ///< longest root-to-leaf path, in edges
  size_t leaves = 0;
  size_t max_children = 0;
};

/// Mutual information (nats) of two binary word-occurrence variables from counts: n_a and n_b
/// observations hold word a and b, n_ab both, out of n. Exact for n_ab = 0 too (not zero there
/// in general). Requires n_ab <= min(n_a, n_b), n_a + n_b - n_ab <= n.
double PairMutualInformation(uint64_t n_a, uint64_t n_b, uint64_t n_ab, uint64_t n);

/// Learns the tree from `obs` (every training patch, labelled or not), rooted at word 0.
/// O(V^2) time and O(V + total words) memory: Prim's algorithm over the dense mutual-information
/// graph, each row of co-occurrence counts gathered on the fly from an inverted index
/// (sum over observations of |z|^2 work in all). Deterministic; ties go to the lower word.
/// kInvalidArgument for a config outside its range (ValidateChowLiuConfig), no observations,
/// an empty vocabulary or inconsistent observations.
Result<kernels::ChowLiuTables> LearnChowLiuTree(const Observations& obs, const ChowLiuConfig& config,
                                                ChowLiuStats* stats = nullptr);

/// Sum of PairMutualInformation over the edges (q, parent[q]) of `parent`, counted from `obs`
/// directly (for tests and statistics).
double TreeMutualInformation(const std::vector<int32_t>& parent, const Observations& obs);

}  // namespace ul::learn

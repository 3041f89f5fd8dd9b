// engine/learn/vocabulary.h
// The visual vocabulary: incremental leader-follower clustering (Duda, Hart & Stork) of the
// standardised training features (SPEC section 2, step 5; paper Sect. 3, ~6,500 words).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/status.h"

namespace ul::learn {

struct LeaderFollowerConfig {
  /// Distance threshold in standardised units (L2): a vector within tau of its nearest centre
  /// joins it, otherwise it founds a new centre. tau sets the vocabulary size; the paper gives
  /// only the size (~6,500 words), so tau is chosen for the data: 2.6 gives 4,837 words from
  /// 60,000 front-end points of SemanticKITTI sequence 00.
  float tau = 2.6f;
  /// The winning centre moves by rate * (x - centre). 0 (default): running mean, rate = 1/(n+1)
  /// for a centre that already holds n vectors, so each centre is the mean of its members.
  float learning_rate = 0.0f;
  /// Order in which vectors are presented (the result depends on it): a seeded Fisher-Yates
  /// shuffle on std::mt19937_64; 0 keeps the input order.
  uint64_t seed = 1;
  /// Vectors per FAISS batch search (batched mode only; the result does not depend on it).
  uint32_t batch_size = 256;
  /// Upper bound on the number of words; once reached, every vector joins its nearest centre.
  /// 0: no bound.
  uint32_t max_words = 0;
};

/// The first setting of `config` outside its range (tau finite and > 0, learning_rate in [0, 1],
/// batch_size >= 1), named by its config key; nullopt when all are in range. LeaderFollower,
/// LeaderFollowerRef and the learn config parser ("vocabulary" section) all check with it.
std::optional<frontend::ConfigProblem> ValidateLeaderFollowerConfig(const LeaderFollowerConfig& config);

/// Cluster centres in standardised feature space.
struct Vocabulary {
  uint32_t dim = 0;              ///< feature dimension (35)
  std::vector<float> centres;    ///< size() x dim, row-major; word q is row q
  std::vector<uint32_t> counts;  ///< training vectors that joined each centre (leader included)
  size_t size() const { return counts.size(); }
};

/// Leader-follower clustering of `n` row-major vectors of `dim` floats. Nearest-centre searches
/// run in batches through a FAISS IndexFlatL2 over the centres as they stood at the start of the
/// batch (BLAS); each vector of the batch is then resolved in order against that top-k, plus the
/// centres moved or founded earlier in the batch, with exact distances, and falls back to a full
/// exact scan whenever the FAISS bound cannot prove the winner. The result is therefore the same,
/// bit for bit, as LeaderFollowerRef's one-by-one algorithm. Deterministic for a config.
/// kInvalidArgument for a config outside its ranges (ValidateLeaderFollowerConfig), n == 0,
/// dim == 0 or a non-finite value. FAISS searches on the calling thread
/// (engine/learn/faiss_threads.h).
Result<Vocabulary> LeaderFollower(const float* x, size_t n, size_t dim, const LeaderFollowerConfig& config);

/// The plain one-by-one algorithm (exact scan of all centres per vector), the reference that
/// LeaderFollower is tested against. Same contract.
Result<Vocabulary> LeaderFollowerRef(const float* x, size_t n, size_t dim, const LeaderFollowerConfig& config);

/// Squared L2 distance summed in double in dimension order: the one distance that both
/// leader-follower variants decide with.
double SquaredDistance(const float* a, const float* b, size_t dim);

}  // namespace ul::learn

// kernels/sparse_exact.h
// sparse_exact (SPEC section 4): ln p(z | C_i) = K_i + sum over touched words q (observed, or
// whose parent is observed) of d_q(l_iq | z) - d_q(l_iq | 0), where K_i is exemplar i's
// log-likelihood of the all-zero observation (WordTermTables::ZeroObservationLogLik, built
// once). The corrections split into one common term per touched word (at the word's base
// level, its most frequent one) plus an inverted index over the exemplars whose level differs
// from the base. Exact for any sensor model and any level count (untouched words have the same
// term as in the all-zero case).
//
// Cost model per patch: O(T) to find the T touched words (observed words and their children;
// T ~ 57 on the paper-sized random model), T common corrections, sum over touched words of
// their posting-list lengths (a double add each; ~E * f_q per word, f_q the share of
// exemplars off the base level; ~570 a patch), and E double writes for K_i + common (full
// SIMD width). Bytes: E * 16 for the constants and the output, 2 lines per touched word (its
// tables entry and WordEntry), 4 bytes per posting. Limit (perf): scattered cache misses, not
// arithmetic: ~T * 2 entry lines and the posting lists' first lines, and the E-double output
// lines, which in a batch of distinct outputs are written to L3 (1.6-2.5 us a patch here; an
// L1 scratch accumulator with streaming output stores, a compact 64-byte entry holding the
// tree links, and prefetching the postings all measured no faster, so they were left out).
// Nothing scales with V.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// Immutable after construction; Evaluate() is thread-safe. `tables` must outlive it.
class SparseExactIndex {
 public:
  SparseExactIndex(const ExemplarModel& model, const WordTermTables& tables);
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const;

 private:
  // Everything one touched word needs, in one cache line: the postings range, the correction
  // at the base level per state, and (2 levels) the extra correction at the other level.
  struct alignas(64) WordEntry {
    uint32_t posting_begin, posting_end;
    double base_delta[4];   ///< [state]; state 0 unused (no correction)
    double other_delta[3];  ///< [state - 1]
  };
  static_assert(sizeof(WordEntry) == 64);
  const WordTermTables& tables_;
  uint32_t num_levels_;
  std::vector<uint8_t> base_level_;     ///< per word, its most frequent level
  std::vector<WordEntry> words_;
  std::vector<uint32_t> posting_exemplar_;  ///< exemplars off the word's base level, by word
  std::vector<uint8_t> posting_level_;      ///< and their levels (unused for 2 levels: the other one)
};

}  // namespace ul::kernels

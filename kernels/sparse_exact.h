// kernels/sparse_exact.h
// sparse_exact (SPEC section 4): ln p(z | C_i) = K_i + sum over touched words q (observed, or
// whose parent is observed) of d_q(l_iq | z) - d_q(l_iq | 0), where K_i is exemplar i's
// log-likelihood of the all-zero observation (WordTermTables::ZeroObservationLogLik, built
// once). The corrections split into one common term per touched word (at the word's base
// level, its most frequent one) plus an inverted index over the exemplars whose level differs
// from the base. Exact for any sensor model and any level count (untouched words have the same
// term as in the all-zero case).
//
// Output (LikelihoodOutput): kSparse, listing only the exemplars some posting reaches, with
// baseline K_i and offset = the common corrections for all others, so that neither this kernel
// nor the class posterior after it (kernels/class_log_sums.h) pays O(E) per patch. (Where the
// postings reach ~45% of the exemplars, as on the paper-sized random model, the dense form
// measured no faster, kernel or posterior, so there is one form.)
//
// Cost model per patch: O(T) to find the T touched words (observed words and their children;
// T ~ 20 on the KITTI-trained model, ~57 on the paper-sized random one), T common corrections,
// then one visit per posting (sum over touched words of their posting-list lengths; ~320 a
// patch on KITTI of E = 4,693, ~560 on the random model of E = 1,055): a double add into an
// E-entry scratch whose untouched mark (-0.0) is read by that same load, so each exemplar is
// listed once without a branch; then per listed exemplar one double written and its scratch
// reset. Bytes: 2 lines per touched word (its tables entry and WordEntry), 4 bytes per
// posting, 8 + 12 per listed exemplar (scratch, output). Limit (perf): the posting visits
// (~1 ns each: a dependent load-add-store) and the touched words' scattered lines; on the
// random model FindTouched (~0.3 us) and the ~450 listed outputs too. Nothing scales with V;
// on KITTI nothing scales with E.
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

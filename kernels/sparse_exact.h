// kernels/sparse_exact.h
// sparse_exact (SPEC section 4): ln p(z | C_i) = K_i + sum over touched words q (observed, or
// whose parent is observed) of d_q(l_iq | z) - d_q(l_iq | 0), where K_i is exemplar i's
// log-likelihood of the all-zero observation (WordTermTables::ZeroObservationLogLik, built
// once). Each touched word's correction splits into one common part (at the word's base level,
// its most frequent one) plus an inverted index over the exemplars whose level differs from the
// base. Exact for any sensor model and any level count (untouched words have the same term as
// in the all-zero case).
//
// The corrections are grouped by observed word, so that the touched words need not be found:
// an observed word q contributes its own correction at state 2 and its children's at state 1
// (when neither its parent nor those children are observed), merged per exemplar at build into
// one "bundle", read in exemplar order. When q's parent is observed as well, q is at state 3,
// not at 2 (its bundle) and 1 (its parent's): a pair fix over q's own postings puts it right.
//
// Output (LikelihoodOutput): kSparse, listing only the exemplars some correction reaches, with
// baseline K_i and offset = the common parts for all others, so that neither this kernel nor
// the class posterior after it (kernels/class_log_sums.h) pays O(E) per patch. (Where the
// corrections reach ~30% of the exemplars, as on the paper-sized random model, the dense form
// measured no faster, kernel or posterior, so there is one form.)
//
// Cost model per patch of O observed words (KITTI-trained model: O ~ 10, E = 4,693; paper-sized
// random model: O ~ 29, E = 1,055): per observed word its 24-byte bundle header and a parent
// bit test; one visit per bundle entry and per pair-fix posting (~285 a patch on KITTI, ~150
// exemplars listed; ~505 on the random model, ~290 listed; merging saves only ~5% of the visits
// of searching the touched words, the gain is that search): a double add into an E-entry
// scratch whose untouched mark (-0.0) is read by that same load, so each exemplar is listed
// once without a branch; then per listed exemplar one double written and its scratch reset.
// Bytes: 12 per bundle entry (read in exemplar order), 8 + 12 per listed exemplar (scratch,
// output). Limit (perf): the visits (~1 ns each, a dependent load-add-store at a scattered
// exemplar) and where they are read from. The floors of bench/correction_floors.h, one double
// add per correction and nothing listed (BM_LikelihoodKernel[Kitti]CorrectionsFloor): read from
// per-word lists at scattered places of the index (lists:1) the random model's corrections take
// ~2.5-3x the time of one list made for the patch beforehand (lists:0), the KITTI model's
// ~1.2-1.8x; this kernel takes ~2x the per-word-list floor on both (bench/RESULTS.md, kernels,
// session 5). Measured and dropped (session 5): listing by a SIMD pass over the E accumulators
// after a plain scatter (slower on the random model, where it should pay most: the scatter
// alone costs nearly what scatter plus listing does), gathering the patch's lists into one before a single scatter loop (the
// copies cost what the loop exits saved), each accumulator beside its constant K_i, and
// prefetching the bundles (no difference beyond the noise).
// Nothing scales with V; nothing scales with E but the build. Build: bundles hold each posting
// list twice (its word's and its parent's), 12 bytes an entry.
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
  // A word's postings range, the common (base-level) part of its correction per state and (2
  // levels) the extra correction at the other level: what the bundles are built from and what
  // the pair fix reads.
  struct alignas(64) WordEntry {
    uint32_t posting_begin, posting_end;
    double base_delta[4];   ///< [state]; state 0 unused (no correction)
    double other_delta[3];  ///< [state - 1]
  };
  static_assert(sizeof(WordEntry) == 64);
  // An observed word's corrections when its parent and children are not observed (its own at
  // state 2, its children's at state 1), merged per exemplar at build; and the fix for when its
  // parent is observed too (state 3 instead of 2 and of the parent bundle's 1).
  struct Bundle {
    uint32_t begin, end;  ///< into bundle_exemplar_ / bundle_delta_, exemplars ascending
    double common;        ///< the base-level parts, common to all exemplars
    double pair_common;   ///< the fix's common part
    double pair_other;    ///< the fix at the other level (2 levels)
    int32_t parent;       ///< the word's parent in the tree, -1 for the root
  };
  void BuildBundles();
  /// d_q(l | state) - d_q(l | 0) less the word's common (base-level) part at that state.
  double Extra(uint32_t q, uint8_t state, uint8_t level) const;

  const WordTermTables& tables_;
  uint32_t num_levels_;
  std::vector<WordEntry> words_;
  std::vector<uint32_t> posting_exemplar_;  ///< exemplars off the word's base level, by word
  std::vector<uint8_t> posting_level_;      ///< and their levels
  std::vector<Bundle> bundles_;             ///< per word
  std::vector<uint32_t> bundle_exemplar_;
  std::vector<double> bundle_delta_;
};

}  // namespace ul::kernels

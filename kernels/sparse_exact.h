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
// Blocks (session 6): the exemplars are put in an order where those that share postings sit
// side by side (a greedy chain, each next the unplaced exemplar sharing most postings with the
// last), and eight consecutive ones form a block. Every bundle and pair fix is kept as entries,
// one per block it reaches: the block's index and lane mask and a row of eight deltas (+0.0 in
// the lanes not reached). One entry is one vector add over the block's eight accumulators
// (kernels/sparse_block_kernels.h), serving ~2.7 corrections on both benchmark models, where the
// per-exemplar scatter spent one dependent load-add-store on each.
//
// Output (LikelihoodOutput): kSparse, listing only the exemplars some correction reaches (the
// lanes of each touched block's mask, compress-stored), with baseline K_i and offset = the
// common parts for all others, so that neither this kernel nor the class posterior after it
// (kernels/class_log_sums.h) pays O(E) per patch. Each exemplar's sum is the same as the
// unblocked kernel's, in the same order (bundles in observation order, a bundle's per-exemplar
// deltas merged at build in the same order); the lanes an entry does not reach add +0.0.
//
// Cost model per patch of O observed words (KITTI-trained model: O ~ 10, E = 4,693; paper-sized
// random model: O ~ 29, E = 1,055): per observed word its bundle header and a parent bit test;
// per entry (~105 on KITTI for ~285 corrections, ~190 on the random model for ~505): a 4-byte
// entry, a 64-byte delta row, and one 64-byte load-add-store of the block (AVX-512; two on AVX2,
// four on SSE4, eight scalar), plus the block's mask OR and a branchless listing; per touched
// block one pass that adds the constants, compress-stores the reached lanes' ids and values and
// resets the block. Bytes: 68 per entry read, 12 per listed exemplar written. Limits: the
// dependent block updates at scattered blocks and the index rows they read (~13 KB a patch on
// the random model, from L2). The floors of bench/correction_floors.h (one scalar add per
// correction) bound per-exemplar kernels only; this one adds a block of corrections at a time.
// Measured and dropped before blocks (session 5): listing by a SIMD pass over all E accumulators,
// one contiguous list per patch, each accumulator beside its constant, prefetching the bundles.
// Nothing scales with V; nothing scales with E but the build (the order: one pass over the
// postings of each placed exemplar's words). Build: bundles hold each posting list twice (its
// word's and its parent's).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "hwy/aligned_allocator.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/sparse_block_kernels.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// Immutable after construction; Evaluate() is thread-safe. `tables` must outlive it.
class SparseExactIndex {
 public:
  SparseExactIndex(const ExemplarModel& model, const WordTermTables& tables);
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const;

  /// Exemplars per slot (kSparseBlock a block; ~0u past the last exemplar): the build's order.
  std::span<const uint32_t> ExemplarOfSlot() const { return exemplar_of_slot_; }

 private:
  // An observed word's corrections when its parent and children are not observed (its own at
  // state 2, its children's at state 1), merged per exemplar at build; and the fix for when its
  // parent is observed too (state 3 instead of 2 and of the parent bundle's 1). Both as entries.
  struct Bundle {
    SparseEntryRange entries;  ///< into entries_
    uint32_t first_value;      ///< where its entries' deltas start in entry_values_
    SparseEntryRange pair;     ///< the pair fix's entries
    uint32_t terms;            ///< exemplars the bundle corrects (merged exemplar-word terms)
    uint32_t pair_terms;       ///< corrections of the pair fix
    double common;             ///< the base-level parts, common to all exemplars
    double pair_common;        ///< the fix's common part
    int32_t parent;            ///< the word's parent in the tree, -1 for the root
  };
  /// Appends one entry per block reached by `corrections` (slot, delta; slots ascending, each
  /// once), their deltas to `values`, and returns their range.
  SparseEntryRange AppendEntries(std::span<const std::pair<uint32_t, double>> corrections,
                                 std::vector<double>* values);

  const WordTermTables& tables_;
  uint32_t num_blocks_ = 0;
  std::vector<Bundle> bundles_;                       ///< per word
  std::vector<SparseEntry> entries_;                  ///< bundles' and pair fixes', one run each
  std::vector<double> entry_values_;                  ///< per entry its deltas, lane order
  std::vector<uint32_t> exemplar_of_slot_;
  hwy::AlignedFreeUniquePtr<double[]> constant_of_slot_;  ///< K_i by slot, 0 past E
};

}  // namespace ul::kernels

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
// one per block it reaches: the block's index, lane mask and where its deltas start (8 bytes),
// the deltas themselves compact (8 bytes a correction, lane order). One entry is one vector add
// over the block's eight accumulators (kernels/sparse_block_kernels.h), its deltas expanded into
// the mask's lanes (+0.0 elsewhere): ~3.0 corrections an entry on the random model, ~2.1 on
// KITTI, where the per-exemplar scatter before spent a dependent load-add-store on each.
//
// Output (LikelihoodOutput): kSparse, listing the exemplars whose corrections sum to non-zero
// (all that some correction reaches but the rare exact cancellations, whose value is the
// unlisted one), found per touched block by one vector compare and compress-stored, with
// baseline K_i and offset = the common parts for all others, so that neither this kernel nor
// the class posterior after it (kernels/class_log_sums.h) pays O(E) per patch. Each exemplar's
// sum is the unblocked kernel's, in the same order (bundles in observation order, pair fix after
// its bundle, a bundle's per-exemplar deltas merged at build q first, then its children).
//
// Cost model per patch of O observed words (KITTI-trained model: O ~ 9.7, E = 4,693, the first
// 100 patches of 02; paper-sized random model: O ~ 29, E = 1,055, 200 patches): per observed word
// a prefetch of its 48-byte bundle header (all asked for before the first is read), the header,
// a parent bit test (branchless: the headers are scattered loads) and three prefetches of its
// entries and deltas; per run (bundle or pair fix; ~40 on the random model, ~12 on KITTI) one
// 128-byte copy of its entries into the patch's list (more for runs past 16 entries); per entry
// (~142 on KITTI for 294 corrections, ~172 on the random model for 508): 8 bytes of entry, its
// deltas (8 bytes each), one touched-flag byte stored, one expanding load and one 64-byte
// load-add-store of the block (AVX-512; on AVX2 two and on SSE4 four vector loads, table
// permutations and adds, all in registers; eight scalar adds); per patch a SIMD scan of the E / 8 touched flags; per touched
// block (~75 on the random model) one compare, the constants added and the listed lanes' ids and
// values compressed and stored whole (12 bytes a listed exemplar: ~149 on KITTI, ~294 on the
// random model), the block reset. Limits (perf, random model, session 7): the adds ~35%, the
// headers and gather ~25%, the listing ~25%, the output copy ~5%. The adds run about as fast as
// the core issues them: neither removing every expanding load (a broadcast of a value the entry
// carries) nor splitting the most reached block's chain of adds over two accumulator sets made
// them faster (timing-only variants, session 7). The floors of bench/correction_floors.h (one scalar add
// per correction) bound per-exemplar kernels, not this one.
// Measured and dropped: (session 5) listing by a SIMD pass over all E accumulators, one
// contiguous list per patch, each accumulator beside its constant; (session 6) full 64-byte delta
// rows (an index of 3.5 MB, slower than compact deltas), a full load and a permutation instead
// of the expanding load (split cache lines), listing blocks on first touch with a mask OR per
// entry (a chain through the mask byte: 1.38x -> 1.17x), Highway Compress + whole stores
// instead of CompressStore (2x slower), two accumulator sets alternating by bundle; (session 7)
// per-word runs with one broadcast delta per word and state instead of bundles (a branchy loop
// over each observed word's children and more runs: 1.5x slower), prefetching every line of a
// bundle's deltas, two patches a pass with their adds interleaved (no faster), gathering in
// chunks of 8 entries (KITTI's ~12-entry bundles then loop: 1-12% slower there).
// Nothing scales with V; nothing scales with E but the build (the order: one pass over the
// postings of each placed exemplar's words; the whole evaluator, term tables included, builds
// in ~0.09 s on KITTI) and the flag scan (E / 64 byte compares). Build: bundles hold each
// posting list twice (its word's and its parent's).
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
  std::vector<uint32_t> exemplar_of_slot_;  ///< the build's order; ~0u past the last exemplar
  hwy::AlignedFreeUniquePtr<double[]> constant_of_slot_;  ///< K_i by slot, 0 past E
};

}  // namespace ul::kernels

// kernels/bailout_schedule.h
// The block structure and thresholds that scalar_bailout and simd_bailout share, so that both
// keep exactly the same survivors (paper Sect. 5.6, SPEC section 4: batched bounds).
//
// What is evaluated (paper eqs. 11-13 with the words in a chosen order): ln p(z | C_e) is the
// sum of d_q over all words, and a word that the observation does not touch (neither it nor
// its parent observed) is at state 0, whose term does not depend on the observation. So the
// untouched words go first, summed at build: every exemplar starts from its all-zero
// log-likelihood K_e (WordTermTables::ZeroObservationLogLik) and then adds, word by word, the
// corrections d_q(l | s_q) - d_q(l | 0) of the touched words, which make K_e + corrections the
// exact log-likelihood (the decomposition sparse_exact uses too). The bail-out's bound is thus
// needed only for what the observation can still change, the touched words that remain:
//  * Order and blocks: the touched words (observed, or whose parent is observed), sorted by
//    informativeness 2 Var of their correction (largest first, ties by word id), in blocks of
//    `block_words`.
//  * Summation: per exemplar, a float sum over the block's words in block order starting from
//    +0.0f, then that block sum is added (float) to the exemplar's running total, which starts
//    at float(K_e).
//  * Test after every block but the last (after the last nothing remains to be saved):
//    best = max running total over the survivors; an exemplar survives iff
//    (best - total) <= threshold (float arithmetic).
//  * Thresholds: Delta* from CatchUpDelta over the touched words after the block (their
//    corrections' spread and 2 Var at their states), plus BailoutOptions::margin_nats, plus the
//    class-aware margin ClassPosteriorMargin(classes, posterior_tolerance); the last block's is
//    +infinity (no test). Solved once per observation and block: batched bounds.
//  * Plan() finds the touched words already in that order (WordTermTables::FindTouchedRanks:
//    precomputed ranks and a bit set, no sort), so both kernels start from the same O(T) plan;
//    the first block's rows are prefetched there.
//
// Why not the paper's literal order (all V words, the untouched ones included, with a bound
// over all that remain)? The bound treats the remaining word differences as independent; on a
// trained model the untouched words' differences are systematic (every word an exemplar has
// and the patch lacks costs it ~0.4 nats, so an exemplar with many words falls behind steadily
// over thousands of words), and the paper's order discarded the eventual best exemplar in ~5%
// of KITTI patches (bench/RESULTS.md, "kernels"). Summed exactly, those words need no bound.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/bailout_bounds.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// One observation's touched words, blocks and thresholds.
struct BailoutPlan {
  std::vector<uint32_t> words;         ///< touched words in evaluation order
  std::vector<const float*> rows;      ///< their correction rows (WordTermTables::CorrectionRow)
  std::vector<uint32_t> block_end;     ///< block b is words [block_end[b-1], block_end[b])
  std::vector<float> block_threshold;  ///< threshold after block b; +infinity after the last
};

/// Immutable after construction; Plan() is thread-safe. `tables` must outlive it.
class BailoutSchedule {
 public:
  /// `exemplar_class`: each exemplar's class (for the class-aware margin).
  BailoutSchedule(const WordTermTables& tables, std::span<const uint16_t> exemplar_class,
                  const BailoutOptions& options);
  /// Nats added to every Delta*: margin_nats plus the class-aware margin.
  double margin() const { return margin_; }

  void Plan(std::span<const uint32_t> observed, BailoutPlan* plan) const;

 private:
  float Threshold(const RemainingWordStats& stats) const;

  const WordTermTables& tables_;
  BailoutOptions options_;
  double log_inv_epsilon_, margin_;
  uint32_t block_;
};

}  // namespace ul::kernels

// kernels/bailout_schedule.h
// The block structure and thresholds that scalar_bailout and simd_bailout share, so that both
// keep exactly the same survivors (paper Sect. 5.6, SPEC section 4: batched bounds).
//
// Evaluation order and blocks (the definition both kernels implement):
//  * Phase A: the touched words (observed, or whose parent is observed), sorted by
//    informativeness 2 Var (largest first, ties by word id), in blocks of `block_words`.
//  * Phase B: every other word, at its state-0 term, in the build-time default order (also by
//    informativeness, which for an untouched word does not depend on the observation), in
//    blocks ("chunks") of `chunk_positions()` default positions; positions of touched words
//    are skipped (they were evaluated in phase A).
//  * Summation: per exemplar, a float sum over the block's words in block order starting from
//    +0.0f, then that block sum is added (float) to the exemplar's running total.
//  * Test after every block but the last: best = max running total over the survivors; an
//    exemplar survives iff (best - total) <= threshold (float arithmetic).
//  * Thresholds: Delta* from CatchUpDelta over the words after the block (phase A: the rest of
//    the touched words at their states plus all words at state 0, a superset of phase B, hence
//    conservative; phase B: the state-0 suffix of the default order, again a superset since
//    skipped words are included), plus BailoutOptions::margin_nats. Phase B's thresholds do
//    not depend on the observation and are solved once at build; phase A's once per observation
//    and block.
//  * Plan() finds the touched words already in phase-A order (WordTermTables::
//    FindTouchedRanks: precomputed ranks and a bit set, no sort), so both kernels start from
//    the same O(T) plan; the first block's rows are prefetched there.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// One observation's phase-A words, blocks and thresholds, and its phase-B skip set.
struct BailoutPlan {
  std::vector<uint32_t> words;          ///< touched words in evaluation order
  std::vector<const float*> rows;       ///< their term rows (WordTermTables::Row)
  std::vector<uint32_t> block_end;      ///< phase-A block b is words [block_end[b-1], block_end[b])
  std::vector<float> block_threshold;   ///< phase-A threshold after block b
  std::vector<uint32_t> skip;           ///< bit p set: default position p was a touched word
  std::vector<uint32_t> chunk_skipped;  ///< per phase-B chunk, how many of its positions are skipped
};

/// Immutable after construction; Plan() is thread-safe. `tables` must outlive it.
class BailoutSchedule {
 public:
  BailoutSchedule(const WordTermTables& tables, const BailoutOptions& options);

  uint32_t chunk_positions() const { return chunk_; }
  uint32_t num_chunks() const { return static_cast<uint32_t>(chunk_threshold_.size()); }
  /// Threshold after phase-B chunk c; +infinity after the last one (no test: nothing remains).
  float chunk_threshold(uint32_t c) const { return chunk_threshold_[c]; }

  void Plan(std::span<const uint32_t> observed, BailoutPlan* plan) const;

 private:
  float Threshold(const RemainingWordStats& stats) const;

  const WordTermTables& tables_;
  BailoutOptions options_;
  double log_inv_epsilon_;
  uint32_t block_, chunk_;
  std::vector<float> chunk_threshold_;
};

}  // namespace ul::kernels

// kernels/word_term_tables.h
// Build-time tables shared by the fast likelihood kernels (SPEC section 4): the word terms
// d_q(level) of eq. (12) for each of the four (z_q, z_parent) states, so that no logarithm is
// taken per observation; each exemplar's log-likelihood of the all-zero observation and the
// touched words' corrections to it (the sparse decomposition both the bail-outs and
// sparse_exact use); per-word bound statistics of those corrections; and the exemplar levels
// packed word-major (lanes = exemplars).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/exemplar_model.h"

namespace ul::kernels {

/// A word's observation state: 2 * z_q + z_parent (the root counts its parent as 0). The
/// word term d_q depends on the observation only through it (eq. 9).
inline uint8_t WordState(bool z_q, bool z_parent) { return static_cast<uint8_t>(2 * z_q + z_parent); }

/// One word whose state differs from the all-zero observation's (observed, or its parent is).
struct TouchedWord {
  uint32_t word;
  uint8_t state;
};

/// Immutable after construction; every accessor is thread-safe. Keeps no reference to the model.
class WordTermTables {
 public:
  explicit WordTermTables(const ExemplarModel& model);

  uint32_t num_words() const { return V_; }
  uint32_t num_levels() const { return L_; }
  uint32_t num_exemplars() const { return E_; }
  /// Floats per term row: 2 when L <= 2 (level 1 of a 1-level model repeats level 0), else 16
  /// so a row loads as one table vector on every target.
  uint32_t row_stride() const { return stride_; }
  /// Bits per packed level: 1 for L <= 2, 4 (a nibble) otherwise.
  uint32_t level_bits() const { return bits_; }
  /// E rounded up to 64 (4 AVX-512 vectors): the padded exemplar count of word-major rows.
  uint32_t padded_exemplars() const { return E_pad_; }

  /// d_q(l) for l < L at observation state `state`, bit-identical to ComputeWordTerms().
  const float* Row(uint8_t state, uint32_t q) const { return &terms_[state][size_t{q} * stride_]; }
  /// The correction a touched word makes to the all-zero observation's term:
  /// float(d_q(l | state) - d_q(l | state 0)) (computed in double); all zero at state 0.
  const float* CorrectionRow(uint8_t state, uint32_t q) const {
    return &corrections_[state][size_t{q} * stride_];
  }
  /// Of the correction at `state`: its spread max_l - min_l over the levels some exemplar
  /// uses, and 2 Var over the exemplars (the bail-out's M and E[X_q^2], SPEC section 4).
  float MaxAbs(uint8_t state, uint32_t q) const { return info_[q].max_abs[state]; }
  float Var2(uint8_t state, uint32_t q) const { return info_[q].var2[state]; }

  /// K_e = ln p(z = 0 | C_e) = sum_q d_q(l_eq | state 0), in double in word order: exemplar
  /// e's log-likelihood of the all-zero observation. Any observation's log-likelihood is K_e
  /// plus the corrections of its touched words (an untouched word is at state 0).
  std::span<const double> ZeroObservationLogLik() const { return zero_loglik_; }
  /// The same rounded to float, padded with zeros to padded_exemplars() entries (the bail-outs'
  /// starting totals).
  const float* ZeroObservationTotals() const { return zero_totals_.data(); }

  std::span<const uint32_t> Children(uint32_t q) const {
    // data() + offset, not &children_[offset]: a tree without edges has no children at all.
    return {children_.data() + info_[q].child_begin, info_[q].child_end - info_[q].child_begin};
  }
  int32_t Parent(uint32_t q) const { return info_[q].parent; }

  /// Observed words and their children with their states, each once, in a deterministic order
  /// (observed order, each followed by its new children). O(observation) time. Thread-safe.
  void FindTouched(std::span<const uint32_t> observed, std::vector<TouchedWord>* out) const;
  /// The same words in the bail-out's order (kernels/bailout_schedule.h) as ranks into
  /// Ranked(): 2 Var of the correction at the word's state descending, ties by word id. That order is total and fixed at
  /// build, so each touched word's precomputed rank (stored beside it in its parent's children
  /// list, so the child's own line is not read) goes into a bit set that is read back in
  /// order: no comparison sort, O(T + 4V / 4096) per observation. Thread-safe.
  void FindTouchedRanks(std::span<const uint32_t> observed, std::vector<uint32_t>* ranks) const;
  /// What the bail-out's plan needs of the (word, state) pair of rank r, in 12 bytes.
  struct RankedWord {
    uint32_t word_state;  ///< q << 2 | state
    float var2, max_abs;  ///< Var2(state, q), MaxAbs(state, q)
    uint32_t word() const { return word_state >> 2; }
    uint8_t state() const { return static_cast<uint8_t>(word_state & 3); }
  };
  const RankedWord& Ranked(uint32_t rank) const { return ranked_[rank]; }

  /// Word-major packed levels: word q's row holds E_pad entries; wm_stride() uint32 per row.
  /// 1 bit: entry e at bit e of the little-endian row. 4 bits: per 32 exemplars 16 bytes,
  /// byte (e % 16) holding exemplar e's nibble low when e % 32 < 16, high otherwise, so that
  /// N <= 16 consecutive exemplars are N consecutive bytes on every target (one load and a
  /// widening, no gather).
  const uint32_t* WordMajor(uint32_t q) const { return &word_major_[size_t{q} * wm_stride_]; }
  /// The uint32 and shift holding exemplar e's entry within a word-major row.
  static void WordMajorSlot(uint32_t bits, uint32_t e, uint32_t* word, uint32_t* shift) {
    if (bits == 1) {
      *word = e / 32;
      *shift = e % 32;
    } else {
      const uint32_t byte = (e / 32) * 16 + e % 16;
      *word = byte / 4;
      *shift = (byte % 4) * 8 + ((e % 32) / 16) * 4;
    }
  }
  uint32_t WordMajorLevel(uint32_t q, uint32_t e) const {
    uint32_t word, shift;
    WordMajorSlot(bits_, e, &word, &shift);
    return (WordMajor(q)[word] >> shift) & ((1u << bits_) - 1);
  }
  const uint32_t* word_major() const { return word_major_.data(); }
  uint32_t wm_stride() const { return wm_stride_; }

 private:
  // Calls visit(q, state, rank) for every touched word, in FindTouched's order.
  template <class Visit>
  void ForEachTouched(std::span<const uint32_t> observed, Visit visit) const;

  uint32_t V_, L_, E_, stride_, bits_, E_pad_, wm_stride_;
  std::vector<float> terms_[4], corrections_[4];
  std::vector<double> zero_loglik_;
  std::vector<float> zero_totals_;
  std::vector<int32_t> parent_;
  std::vector<uint32_t> child_begin_, children_;
  std::vector<uint32_t> word_major_;
  std::vector<RankedWord> ranked_;
  std::vector<uint32_t> child_rank_;  ///< rank of (children_[k], state 1), beside children_[k]
  // What a touched word needs per observation, in one cache line (the per-observation cost is
  // dominated by such scattered look-ups, not by arithmetic).
  struct alignas(64) WordInfo {
    int32_t parent;
    uint32_t child_begin, child_end;
    float var2[4], max_abs[4];
    uint32_t rank[4];  ///< of (q, state) in the bail-out's order over all 4V pairs
  };
  static_assert(sizeof(WordInfo) == 64);
  std::vector<WordInfo> info_;
};

}  // namespace ul::kernels

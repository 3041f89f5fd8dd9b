// kernels/bailout_schedule.cc
// Blocks, evaluation order and batched Bennett thresholds shared by both bail-out kernels
// (paper Sect. 5.6; SPEC section 4).
#include "kernels/bailout_schedule.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace ul::kernels {
namespace {

RemainingWordStats Combine(const RemainingWordStats& a, const RemainingWordStats& b) {
  return {a.var_sum + b.var_sum, std::max(a.max_abs, b.max_abs), a.sum_abs + b.sum_abs,
          a.sum_sq + b.sum_sq};
}

}  // namespace

BailoutSchedule::BailoutSchedule(const WordTermTables& tables, const BailoutOptions& options)
    : tables_(tables), options_(options), log_inv_epsilon_(-std::log(options.epsilon)) {
  block_ = options.block_words == 0 ? 32 : options.block_words;
  chunk_ = (block_ + 31) / 32 * 32;
  const uint32_t V = tables.num_words();
  const uint32_t chunks = (V + chunk_ - 1) / chunk_;
  chunk_threshold_.resize(chunks);
  for (uint32_t c = 0; c < chunks; ++c) {
    chunk_threshold_[c] = c + 1 == chunks ? std::numeric_limits<float>::infinity()
                                          : Threshold(tables.DefaultSuffix((c + 1) * chunk_));
  }
}

float BailoutSchedule::Threshold(const RemainingWordStats& stats) const {
  return static_cast<float>(CatchUpDeltaForLog(stats, log_inv_epsilon_, options_.hoeffding) +
                            options_.margin_nats);
}

void BailoutSchedule::Plan(std::span<const uint32_t> observed, BailoutPlan* plan) const {
  thread_local std::vector<uint32_t> ranks;
  tables_.FindTouchedRanks(observed, &ranks);
  const size_t n = ranks.size();
  plan->words.resize(n);
  plan->rows.resize(n);
  plan->skip.assign(tables_.position_words(), 0u);
  plan->chunk_skipped.assign(num_chunks(), 0u);
  const uint32_t row_bytes = tables_.wm_stride() * 4;
  for (size_t k = 0; k < n; ++k) {
    const WordTermTables::RankedWord& w = tables_.Ranked(ranks[k]);
    const uint32_t q = w.word();
    plan->words[k] = q;
    plan->rows[k] = tables_.Row(w.state(), q);
    plan->skip[w.position / 32] |= 1u << (w.position % 32);
    ++plan->chunk_skipped[w.position / chunk_];
    if (k < block_) {
      // The first block reads these rows for every exemplar: start their (scattered) lines
      // loading now, behind the threshold solves below.
      const char* row = reinterpret_cast<const char*>(tables_.WordMajor(q));
      for (uint32_t b = 0; b < row_bytes; b += 64) __builtin_prefetch(row + b);
    }
  }
  // Suffix statistics of the touched words, then one threshold per phase-A block.
  thread_local std::vector<RemainingWordStats> suffix;
  suffix.assign(n + 1, RemainingWordStats{});
  for (size_t k = n; k-- > 0;) {
    const WordTermTables::RankedWord& w = tables_.Ranked(ranks[k]);
    const double m = w.max_abs;
    suffix[k] = Combine(suffix[k + 1], {w.var2, m, m, m * m});
  }
  const RemainingWordStats phase_b = tables_.DefaultSuffix(0);
  plan->block_end.clear();
  plan->block_threshold.clear();
  for (size_t begin = 0; begin < n; begin += block_) {
    const size_t end = std::min<size_t>(begin + block_, n);
    plan->block_end.push_back(static_cast<uint32_t>(end));
    plan->block_threshold.push_back(Threshold(Combine(suffix[end], phase_b)));
  }
}

}  // namespace ul::kernels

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
    : tables_(tables), options_(options) {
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
  return static_cast<float>(CatchUpDelta(stats, options_.epsilon, options_.hoeffding) +
                            options_.margin_nats);
}

void BailoutSchedule::Plan(std::span<const uint32_t> observed, BailoutPlan* plan) const {
  thread_local std::vector<TouchedWord> touched;
  tables_.FindTouched(observed, &touched);
  // Sort keys: informativeness descending, then word id, with the state in the low bits
  // (Var2 >= 0, so its float bits order like the value; V < 2^30).
  thread_local std::vector<uint64_t> keys;
  keys.resize(touched.size());
  for (size_t k = 0; k < touched.size(); ++k) {
    const auto [q, s] = touched[k];
    const uint32_t var_bits = std::bit_cast<uint32_t>(tables_.Var2(s, q));
    keys[k] = uint64_t{~var_bits} << 32 | uint64_t{q} << 2 | s;
  }
  std::sort(keys.begin(), keys.end());
  for (size_t k = 0; k < touched.size(); ++k) {
    touched[k] = {static_cast<uint32_t>(keys[k] >> 2) & 0x3FFFFFFFu, static_cast<uint8_t>(keys[k] & 3)};
  }
  const size_t n = touched.size();
  plan->words.resize(n);
  plan->rows.resize(n);
  plan->skip.assign(tables_.position_words(), 0u);
  plan->chunk_skipped.assign(num_chunks(), 0u);
  for (size_t k = 0; k < n; ++k) {
    const auto [q, s] = touched[k];
    plan->words[k] = q;
    plan->rows[k] = tables_.Row(s, q);
    const uint32_t p = tables_.DefaultPosition(q);
    plan->skip[p / 32] |= 1u << (p % 32);
    ++plan->chunk_skipped[p / chunk_];
  }
  // Suffix statistics of the touched words, then one threshold per phase-A block.
  thread_local std::vector<RemainingWordStats> suffix;
  suffix.assign(n + 1, RemainingWordStats{});
  for (size_t k = n; k-- > 0;) {
    const auto [q, s] = touched[k];
    const double m = tables_.MaxAbs(s, q);
    suffix[k] = Combine(suffix[k + 1], {tables_.Var2(s, q), m, m, m * m});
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

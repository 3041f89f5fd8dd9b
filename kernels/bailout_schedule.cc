// kernels/bailout_schedule.cc
// Blocks, evaluation order and batched Bennett thresholds shared by both bail-out kernels
// (paper Sect. 5.6; SPEC section 4).
#include "kernels/bailout_schedule.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ul::kernels {

BailoutSchedule::BailoutSchedule(const WordTermTables& tables,
                                 std::span<const uint16_t> exemplar_class,
                                 const BailoutOptions& options)
    : tables_(tables),
      options_(options),
      log_inv_epsilon_(-std::log(options.epsilon)),
      margin_(options.margin_nats +
              ClassPosteriorMargin(exemplar_class, options.posterior_tolerance)) {
  block_ = options.block_words == 0 ? 32 : options.block_words;
}

float BailoutSchedule::Threshold(const RemainingWordStats& stats) const {
  const double delta = CatchUpDeltaForLog(stats, log_inv_epsilon_, options_.hoeffding);
  return static_cast<float>(delta + margin_);
}

void BailoutSchedule::Plan(std::span<const uint32_t> observed, BailoutPlan* plan) const {
  thread_local std::vector<uint32_t> ranks;
  tables_.FindTouchedRanks(observed, &ranks);
  const size_t n = ranks.size();
  plan->words.resize(n);
  plan->rows.resize(n);
  const uint32_t row_bytes = tables_.wm_stride() * 4;
  for (size_t k = 0; k < n; ++k) {
    const WordTermTables::RankedWord& w = tables_.Ranked(ranks[k]);
    const uint32_t q = w.word();
    plan->words[k] = q;
    plan->rows[k] = tables_.CorrectionRow(w.state(), q);
    if (k < block_) {
      // The first block reads these rows for every exemplar: start their (scattered) lines
      // loading now, behind the threshold solves below.
      const char* row = reinterpret_cast<const char*>(tables_.WordMajor(q));
      for (uint32_t b = 0; b < row_bytes; b += 64) __builtin_prefetch(row + b);
    }
  }
  plan->block_end.clear();
  plan->block_threshold.clear();
  for (size_t begin = 0; begin < n; begin += block_) {
    plan->block_end.push_back(static_cast<uint32_t>(std::min<size_t>(begin + block_, n)));
  }
  // Statistics of the words after each block, accumulated from the back: one threshold a block.
  plan->block_threshold.resize(plan->block_end.size());
  RemainingWordStats rest;
  size_t k = n;
  for (size_t b = plan->block_end.size(); b-- > 0;) {
    plan->block_threshold[b] = b + 1 == plan->block_end.size()
                                   ? std::numeric_limits<float>::infinity()
                                   : Threshold(rest);
    const size_t begin = b == 0 ? 0 : plan->block_end[b - 1];
    for (; k > begin; --k) {
      const WordTermTables::RankedWord& w = tables_.Ranked(ranks[k - 1]);
      const double m = w.max_abs;
      rest = {rest.var_sum + w.var2, std::max(rest.max_abs, m), rest.sum_abs + m,
              rest.sum_sq + m * m};
    }
  }
}

}  // namespace ul::kernels

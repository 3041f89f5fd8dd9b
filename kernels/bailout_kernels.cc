// kernels/bailout_kernels.cc
// scalar_bailout and simd_bailout: the block structure of kernels/bailout_schedule.h, in plain
// C++ and on the SIMD lockstep kernels (paper Sect. 5.6; SPEC section 4).
#include "kernels/bailout_kernels.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "kernels/lockstep_kernels.h"

namespace ul::kernels {
namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();

}  // namespace

void ScalarBailout(const WordTermTables& tables, const BailoutSchedule& schedule,
                   std::span<const uint32_t> observed, LikelihoodOutput* out) {
  BailoutPlan plan;
  schedule.Plan(observed, &plan);
  const uint32_t E = tables.num_exemplars();
  std::vector<uint32_t> alive(E);
  std::iota(alive.begin(), alive.end(), 0u);
  const float* zero = tables.ZeroObservationTotals();
  std::vector<float> total(zero, zero + E);
  uint64_t terms = 0;
  const uint32_t bits = tables.level_bits(), mask = (1u << bits) - 1;
  size_t begin = 0;
  for (size_t b = 0; b < plan.block_end.size(); ++b) {
    const size_t end = plan.block_end[b];
    // Levels from the word-major packed rows (the block's rows stay in L1 across exemplars).
    for (uint32_t e : alive) {
      uint32_t word, shift;
      WordTermTables::WordMajorSlot(bits, e, &word, &shift);
      float s = 0.0f;
      for (size_t k = begin; k < end; ++k) {
        const uint32_t level = (tables.WordMajor(plan.words[k])[word] >> shift) & mask;
        s += plan.rows[k][level];
      }
      total[e] += s;
    }
    terms += alive.size() * (end - begin);
    const float threshold = plan.block_threshold[b];
    if (!std::isinf(threshold)) {
      float best = kNegInf;
      for (uint32_t e : alive) best = std::max(best, total[e]);
      std::erase_if(alive, [&](uint32_t e) { return !(best - total[e] <= threshold); });
    }
    begin = end;
  }
  if (alive.size() < E) {
    out->SetListed(LikelihoodOutput::Form::kSurvivors, E, alive);
    for (size_t j = 0; j < alive.size(); ++j) out->log_lik[j] = total[alive[j]];
  } else {
    out->SetDense(E);
    for (uint32_t e = 0; e < E; ++e) out->log_lik[e] = total[e];
  }
  out->terms_evaluated = terms;
}

void SimdBailoutBatch(const WordTermTables& tables, const BailoutSchedule& schedule,
                      std::span<const std::span<const uint32_t>> observations,
                      std::span<LikelihoodOutput> outs) {
  const LockstepLayout layout = MakeLockstepLayout(tables);
  const uint32_t E = tables.num_exemplars();
  const float* zero = tables.ZeroObservationTotals();
  // Lanes: (exemplar id, running total) of the survivors, padded for full vectors.
  std::vector<int32_t> ids(tables.padded_exemplars() + kLanePadding);
  std::vector<float> totals(tables.padded_exemplars() + kLanePadding);
  std::vector<float> first_block(tables.padded_exemplars());
  BailoutPlan plan;
  for (size_t i = 0; i < observations.size(); ++i) {
    schedule.Plan(observations[i], &plan);
    LikelihoodOutput& out = outs[i];
    out.terms_evaluated = 0;
    const size_t blocks = plan.block_end.size();
    if (blocks == 0) {  // nothing touched: every exemplar is at its all-zero log-likelihood
      out.SetDense(E);
      WidenToDoubles(zero, out.log_lik.data(), E);
      continue;
    }
    // The first block over consecutive lanes (all exemplars), from the starting totals.
    LockstepAccumulateAll(layout, plan.words.data(), plan.rows.data(), plan.block_end[0], zero,
                          first_block.data());
    out.terms_evaluated += uint64_t{E} * plan.block_end[0];
    if (blocks == 1) {  // no test: every exemplar's total is its exact log-likelihood
      out.SetDense(E);
      WidenToDoubles(first_block.data(), out.log_lik.data(), E);
      continue;
    }
    size_t count = LockstepCompactFirst(first_block.data(), E, LockstepMax(first_block.data(), E),
                                        plan.block_threshold[0], ids.data(), totals.data());
    for (size_t b = 1; b < blocks; ++b) {
      const size_t begin = plan.block_end[b - 1], end = plan.block_end[b];
      LockstepAccumulateSurvivors(layout, ids.data(), count, plan.words.data() + begin,
                                  plan.rows.data() + begin, end - begin, totals.data());
      out.terms_evaluated += count * (end - begin);
      const float threshold = plan.block_threshold[b];
      if (!std::isinf(threshold)) {
        count = LockstepCompact(ids.data(), totals.data(), count,
                                LockstepMax(totals.data(), count), threshold);
      }
    }
    // After a test discarded exemplars only the survivors are written, not E -infinities.
    out.SetListed(LikelihoodOutput::Form::kSurvivors, E,
                  {reinterpret_cast<const uint32_t*>(ids.data()), count});
    WidenToDoubles(totals.data(), out.log_lik.data(), count);
  }
}

}  // namespace ul::kernels

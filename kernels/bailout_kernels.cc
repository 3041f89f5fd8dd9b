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

void ScalarBailout(const WordTermTables& tables,
                   const BailoutSchedule& schedule, std::span<const uint32_t> observed,
                   LikelihoodOutput* out) {
  BailoutPlan plan;
  schedule.Plan(observed, &plan);
  const uint32_t E = tables.num_exemplars(), V = tables.num_words();
  std::vector<uint32_t> alive(E);
  std::iota(alive.begin(), alive.end(), 0u);
  std::vector<float> total(E, 0.0f);
  uint64_t terms = 0;
  const uint32_t bits = tables.level_bits(), mask = (1u << bits) - 1;
  auto test = [&](float threshold) {
    if (std::isinf(threshold)) return;
    float best = kNegInf;
    for (uint32_t e : alive) best = std::max(best, total[e]);
    std::erase_if(alive, [&](uint32_t e) { return !(best - total[e] <= threshold); });
  };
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
    test(plan.block_threshold[b]);
    begin = end;
  }
  const uint32_t chunk = schedule.chunk_positions();
  for (uint32_t c = 0; c < schedule.num_chunks(); ++c) {
    const uint32_t p0 = c * chunk, p1 = std::min(p0 + chunk, V);
    for (uint32_t e : alive) {
      float s = 0.0f;
      for (uint32_t p = p0; p < p1; ++p) {
        if ((plan.skip[p / 32] >> (p % 32)) & 1u) continue;
        s += tables.DefaultRow(p)[tables.ExemplarMajorLevel(e, p)];
      }
      total[e] += s;
    }
    terms += alive.size() * ((p1 - p0) - plan.chunk_skipped[c]);
    test(schedule.chunk_threshold(c));
  }
  out->log_lik.resize(E);
  FillDoubles(out->log_lik.data(), E, -std::numeric_limits<double>::infinity());
  for (uint32_t e : alive) out->log_lik[e] = total[e];
  out->terms_evaluated = terms;
}

namespace {

// Lanes of one pass: (exemplar id, patch index, running total), padded for full vectors.
struct Lanes {
  std::vector<int32_t> ids, patches;
  std::vector<float> totals;
  size_t count = 0;
  void Reserve(size_t n) {
    ids.assign(n + kLanePadding, 0);
    patches.assign(n + kLanePadding, 0);
    totals.assign(n + kLanePadding, 0.0f);
  }
};

void SimdBailoutPass(const WordTermTables& tables, const BailoutSchedule& schedule,
                     std::span<const std::span<const uint32_t>> observations,
                     std::span<LikelihoodOutput> outs) {
  const LockstepLayout layout = MakeLockstepLayout(tables);
  const uint32_t E = tables.num_exemplars(), V = tables.num_words();
  const size_t P = observations.size();
  const uint32_t skip_stride = tables.position_words();
  std::vector<uint32_t> skip(P * skip_stride + kLanePadding, 0u);
  std::vector<uint64_t> terms(P, 0);
  const uint32_t chunks = schedule.num_chunks();
  std::vector<uint32_t> chunk_skipped(P * chunks);
  // Phase-A survivors of each patch, pooled below.
  std::vector<int32_t> pooled_ids, pooled_patches;
  std::vector<float> pooled_totals;
  Lanes one;
  one.Reserve(tables.padded_exemplars());
  std::vector<float> first_block(tables.padded_exemplars());
  BailoutPlan plan;
  for (size_t i = 0; i < P; ++i) {
    // Phase A, this patch alone: the first block over consecutive lanes (all exemplars, totals
    // stored rather than added to zeros), its test making the ids, then compacted lanes.
    schedule.Plan(observations[i], &plan);
    std::copy(plan.skip.begin(), plan.skip.end(), &skip[i * skip_stride]);
    std::copy(plan.chunk_skipped.begin(), plan.chunk_skipped.end(), &chunk_skipped[i * chunks]);
    if (plan.block_end.empty()) {  // nothing touched: every exemplar enters phase B at 0
      std::iota(one.ids.begin(), one.ids.begin() + E, 0);
      std::fill_n(one.totals.begin(), E, 0.0f);
      one.count = E;
    }
    size_t begin = 0;
    for (size_t b = 0; b < plan.block_end.size(); ++b) {
      const size_t end = plan.block_end[b];
      if (b == 0) {
        LockstepAccumulateAll(layout, plan.words.data(), plan.rows.data(), end, first_block.data(),
                              /*overwrite=*/true);
        terms[i] += uint64_t{E} * end;
        one.count = LockstepCompactFirst(first_block.data(), E, LockstepMax(first_block.data(), E),
                                         plan.block_threshold[0], one.ids.data(), one.totals.data());
      } else {
        LockstepAccumulateSurvivors(layout, one.ids.data(), one.count, plan.words.data() + begin,
                                    plan.rows.data() + begin, end - begin, one.totals.data());
        terms[i] += one.count * (end - begin);
        const float best = LockstepMax(one.totals.data(), one.count);
        one.count = LockstepCompact(one.ids.data(), one.patches.data(), one.totals.data(),
                                    one.count, &best, plan.block_threshold[b]);
      }
      begin = end;
    }
    pooled_ids.insert(pooled_ids.end(), one.ids.begin(), one.ids.begin() + one.count);
    pooled_patches.insert(pooled_patches.end(), one.count, static_cast<int32_t>(i));
    pooled_totals.insert(pooled_totals.end(), one.totals.begin(), one.totals.begin() + one.count);
  }
  Lanes pool;
  pool.Reserve(pooled_ids.size());
  pool.count = pooled_ids.size();
  std::copy(pooled_ids.begin(), pooled_ids.end(), pool.ids.begin());
  std::copy(pooled_patches.begin(), pooled_patches.end(), pool.patches.begin());
  std::copy(pooled_totals.begin(), pooled_totals.end(), pool.totals.begin());

  // Phase B, pooled over the patches: lanes stay full however few each patch keeps.
  std::vector<float> best(P);
  std::vector<uint64_t> alive(P);
  auto count_alive = [&] {
    std::fill(alive.begin(), alive.end(), 0);
    for (size_t j = 0; j < pool.count; ++j) ++alive[pool.patches[j]];
  };
  count_alive();
  const uint32_t chunk = schedule.chunk_positions();
  for (uint32_t c = 0; c < schedule.num_chunks(); ++c) {
    const uint32_t p0 = c * chunk, p1 = std::min(p0 + chunk, V);
    LockstepAccumulateDefault(layout, pool.ids.data(), pool.patches.data(), pool.count, p0, p1,
                              skip.data(), skip_stride, pool.totals.data());
    for (size_t i = 0; i < P; ++i) terms[i] += alive[i] * ((p1 - p0) - chunk_skipped[i * chunks + c]);
    const float threshold = schedule.chunk_threshold(c);
    // Every patch keeps its best, so with one lane per patch the test cannot drop anything.
    if (std::isinf(threshold) || pool.count == P) continue;
    std::fill(best.begin(), best.end(), kNegInf);
    for (size_t j = 0; j < pool.count; ++j) {
      best[pool.patches[j]] = std::max(best[pool.patches[j]], pool.totals[j]);
    }
    const size_t before = pool.count;
    pool.count = LockstepCompact(pool.ids.data(), pool.patches.data(), pool.totals.data(),
                                 pool.count, best.data(), threshold);
    if (pool.count != before) count_alive();
  }
  for (size_t i = 0; i < P; ++i) {
    outs[i].log_lik.resize(E);
    FillDoubles(outs[i].log_lik.data(), E, -std::numeric_limits<double>::infinity());
    outs[i].terms_evaluated = terms[i];
  }
  for (size_t j = 0; j < pool.count; ++j) outs[pool.patches[j]].log_lik[pool.ids[j]] = pool.totals[j];
}

}  // namespace

void SimdBailoutBatch(const WordTermTables& tables, const BailoutSchedule& schedule,
                      std::span<const std::span<const uint32_t>> observations,
                      std::span<LikelihoodOutput> outs) {
  for (size_t i = 0; i < observations.size(); i += kMaxBatch) {
    const size_t n = std::min(kMaxBatch, observations.size() - i);
    SimdBailoutPass(tables, schedule, observations.subspan(i, n), outs.subspan(i, n));
  }
}

}  // namespace ul::kernels

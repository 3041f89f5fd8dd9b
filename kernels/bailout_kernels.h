// kernels/bailout_kernels.h
// The two bail-out kernels (paper Sect. 5.6; SPEC section 4): scalar_bailout in plain C++ and
// simd_bailout on the lockstep kernels, both implementing exactly the blocks, order, float
// summation and tests of kernels/bailout_schedule.h, so they keep the same survivors.
//
// Cost model per patch (2 levels; T touched words, S_b survivors after block b, V words, E
// exemplars; paper-sized random model: T ~ 57, E = 1,055, V = 6,500, S_0 ~ 1-3):
//  * both (shared, BailoutSchedule::Plan): the touched words in phase-A order from precomputed
//    ranks and a bit set (O(T), no comparison sort; ~T + T/2 scattered L2/L3 lines: the
//    observed words' info and children, the ranked entries), the first block's word-major rows
//    prefetched (E/8 bytes each), one Bennett solve per phase-A block (a few Newton steps, one
//    asinh each); phase B's thresholds were solved at build. ~1.5-2 us, memory-latency bound.
//  * both: the E-double output, -infinity but for the survivors (E * 8 bytes, SIMD stores).
//  * scalar_bailout: E * block + sum_b S_b * words_b terms, each a bit (nibble) extraction
//    from the same packed rows the SIMD kernel reads (word-major in phase A, whose block rows
//    stay in L1; exemplar-major in phase B) and a dependent float add (~1 ns). Limit: the
//    serial add chain per exemplar and the level extraction (~34 us of the first block alone).
//  * simd_bailout: the first block over all exemplars in N-lane groups, storing its sums (no
//    zeroed totals) at 2 vector uops (blend, add) per N terms (E * 32 / 16 = 2,112 group-words,
//    ~1 us); its test makes the survivors' ids from the lane index (no id input), skipping
//    groups with no survivor; later phase-A blocks gather the survivors' levels; phase B pools
//    the survivors of up to kMaxBatch patches into full lanes (one 32-bit gather per 32 terms
//    per lane, ~5 vector uops per N terms). Limit: after the first block the per-patch work
//    that SIMD does not shrink (the shared plan and output, ~40% of its time).
#pragma once

#include <cstdint>
#include <span>

#include "kernels/bailout_schedule.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// Patches pooled per simd_bailout pass: with ~1-2 survivors each, 64 patches fill 4-8 lane
/// groups, so phase B runs several independent add chains (16 left single-group chains).
inline constexpr size_t kMaxBatch = 64;

/// scalar_bailout for one observation.
void ScalarBailout(const WordTermTables& tables,
                   const BailoutSchedule& schedule, std::span<const uint32_t> observed,
                   LikelihoodOutput* out);

/// simd_bailout for several observations (any count; pooled kMaxBatch at a time).
void SimdBailoutBatch(const WordTermTables& tables, const BailoutSchedule& schedule,
                      std::span<const std::span<const uint32_t>> observations,
                      std::span<LikelihoodOutput> outs);

}  // namespace ul::kernels

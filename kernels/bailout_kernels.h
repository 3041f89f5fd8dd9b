// kernels/bailout_kernels.h
// The two bail-out kernels (paper Sect. 5.6; SPEC section 4): scalar_bailout in plain C++ and
// simd_bailout on the lockstep kernels, both implementing exactly the starting totals, blocks,
// order, float summation and tests of kernels/bailout_schedule.h, so they keep the same
// survivors.
//
// Cost model per patch (2 levels; T touched words, S_b survivors after block b, E exemplars;
// paper-sized random model: T ~ 57, E = 1,055, one or two blocks, S_0 a few; KITTI-trained
// model: T ~ 17, E = 4,691, mostly one block):
//  * both (shared, BailoutSchedule::Plan): the touched words in order from precomputed ranks
//    and a bit set (O(T), no comparison sort; ~T + T/2 scattered L2/L3 lines: the observed
//    words' info and children, the ranked entries), the first block's word-major rows
//    prefetched (E/8 bytes each), one Bennett solve per block but the last (a few Newton
//    steps, one asinh each). ~1-1.5 us, memory-latency bound.
//  * both: the output: the survivors' ids and totals when a test discarded any (kSurvivors,
//    12 bytes a survivor), else every total widened (kDense, E * 8 bytes, SIMD stores).
//  * scalar_bailout: E * min(T, block) + sum_b S_b * words_b terms, each a bit (nibble)
//    extraction from the word-major rows (the block's rows stay in L1 across exemplars) and a
//    dependent float add (~1 ns), plus E float starting totals read. Limit: the serial add
//    chain per exemplar and the level extraction (~34 us for the first block on the random
//    model).
//  * simd_bailout: the first block over all exemplars in N-lane groups from the starting
//    totals, at 2 vector uops (blend, add) per N terms (E * 32 / 16 = 2,112 group-words, ~1 us);
//    its test makes the survivors' ids from the lane index (no id input), skipping groups with
//    no survivor; later blocks gather the survivors' levels (one 32-bit gather per word and
//    lane group). Limit: the per-patch work that SIMD does not shrink (the shared plan and the
//    output).
// Patches are not pooled: with the untouched words summed at build there is no long phase
// that all patches share, and each patch's touched words differ.
#pragma once

#include <cstdint>
#include <span>

#include "kernels/bailout_schedule.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// scalar_bailout for one observation.
void ScalarBailout(const WordTermTables& tables, const BailoutSchedule& schedule,
                   std::span<const uint32_t> observed, LikelihoodOutput* out);

/// simd_bailout for several observations (any count; buffers shared across them).
void SimdBailoutBatch(const WordTermTables& tables, const BailoutSchedule& schedule,
                      std::span<const std::span<const uint32_t>> observations,
                      std::span<LikelihoodOutput> outs);

}  // namespace ul::kernels

// kernels/bailout_kernels.h
// The two bail-out kernels (paper Sect. 5.6; SPEC section 4): scalar_bailout in plain C++ and
// simd_bailout on the lockstep kernels, both implementing exactly the blocks, order, float
// summation and tests of kernels/bailout_schedule.h, so they keep the same survivors.
//
// Cost model per patch (2 levels; T touched words, S_b survivors after block b, V words, E
// exemplars; paper-sized: T ~ 100-250, E = 1,055, V = 6,500):
//  * both: Plan() is O(T log T) plus O(T / block) Bennett solves (each a few Newton steps);
//    phase B thresholds were solved at build.
//  * scalar_bailout: E * block + sum_b S_b * words_b terms, each a bit (nibble) extraction
//    from the same packed rows the SIMD kernel reads (word-major in phase A, whose block rows
//    stay in L1; exemplar-major in phase B) and a dependent float add (~1 ns). Limit: the
//    serial add chain per exemplar and the level extraction.
//  * simd_bailout: the same terms in N-lane groups; phase B pools the survivors of up to
//    kMaxBatch patches into full lanes (one 32-bit gather per 32 terms per lane). Limit: the
//    per-word blend/add issue rate in phase B and, for tiny survivor sets, the per-block
//    bookkeeping (best per patch, compaction).
#pragma once

#include <cstdint>
#include <span>

#include "kernels/bailout_schedule.h"
#include "kernels/likelihood_evaluator.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// Patches pooled per simd_bailout pass.
inline constexpr size_t kMaxBatch = 16;

/// scalar_bailout for one observation.
void ScalarBailout(const WordTermTables& tables,
                   const BailoutSchedule& schedule, std::span<const uint32_t> observed,
                   LikelihoodOutput* out);

/// simd_bailout for several observations (any count; pooled kMaxBatch at a time).
void SimdBailoutBatch(const WordTermTables& tables, const BailoutSchedule& schedule,
                      std::span<const std::span<const uint32_t>> observations,
                      std::span<LikelihoodOutput> outs);

}  // namespace ul::kernels

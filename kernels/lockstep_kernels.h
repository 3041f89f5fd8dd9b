// kernels/lockstep_kernels.h
// SIMD lockstep accumulation of exemplar log-likelihoods (paper eqs. 11-13, Sect. 5.6; SPEC
// sections 4 and 7): exemplars across lanes, one word at a time, levels read from packed
// bits (2 levels: a mask selects between the word's two terms) or nibbles (up to 16 levels:
// an in-register TableLookupLanes of the word's level terms). Highway, dynamic dispatch.
//
// Every function adds, per lane, a float block sum (from +0.0f, over the given words in the
// given order) to the lane's running total: the summation order kernels/bailout_schedule.h
// defines, which the scalar bail-out reproduces exactly.
//
// Cost model (2 levels, E exemplars, V words, N float lanes; AVX-512: N = 16):
//  * LockstepMaskedSumAll (simd_full, 2 levels): per word and N exemplars one mask load (N
//    bits) shared by 4 patches, then one masked add per patch; E*V/N = 1,055 x 6,500 / 16 =
//    430 k mask loads per 4 patches and 430 k masked adds per patch, streaming E*V/8 bytes of
//    bits (860 kB, L2-resident) once per 4 patches. Limit: the masked-add issue rate.
//  * LockstepAccumulateAll (simd_full with more levels, the bail-outs' first block): per word
//    and N exemplars one mask load (or a nibble gather), one blend of two broadcast terms (or
//    a table look-up), one add. Four lane groups per tile hide the add latency.
//  * LockstepAccumulateSurvivors (the bail-outs' later blocks): one 32-bit gather per word and
//    lane group (the survivors' ids are arbitrary), so about 4x the cost per term of the
//    above; only the survivors of the first block take this path.
//  * LockstepCompact: one compare against the block's threshold per lane group, then
//    CompressStore of ids and totals (lanes stay full); groups without a survivor skip the
//    stores. LockstepCompactFirst: the same for the first block, the ids made from the lane
//    index.
//  * FillDoubles / AddToDoubles / WidenToDoubles: the E-double outputs with full-width stores
//    (the baseline x86-64 build would use SSE2).
// Multi-level: nibbles; the level term comes from TableLookupLanes when L <= N, else a gather.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/word_term_tables.h"

namespace ul::kernels {

/// Raw views of WordTermTables for the per-target code (no Highway or STL types cross).
struct LockstepLayout {
  const uint32_t* word_major;
  uint32_t wm_stride;
  uint32_t level_bits;  ///< 1 or 4
  uint32_t num_levels;
  uint32_t num_exemplars;
};
LockstepLayout MakeLockstepLayout(const WordTermTables& tables);

/// Lane arrays (ids, patches, totals) need this many entries beyond their count.
inline constexpr size_t kLanePadding = 16;

/// totals[e] = base[e] + block sum over `words` (term rows `rows`) for all e < E, lanes =
/// consecutive exemplars; `base` may be `totals` (accumulate in place). Both have
/// padded_exemplars() entries.
void LockstepAccumulateAll(const LockstepLayout& layout, const uint32_t* words,
                           const float* const* rows, size_t num_words, const float* base,
                           float* totals);

/// Patches per LockstepMaskedSumAll pass.
inline constexpr size_t kMaskedSumPatches = 4;

/// simd_full with 2 levels (level_bits() == 1): ln p(z|C_e) = sum_q v0_q + sum_{q: level 1} w_q
/// with w_q = v1_q - v0_q (SPEC section 3), so each term is one masked add. For each patch
/// p < num_patches <= kMaskedSumPatches: totals[p][e] += float sum, in `words` order, of
/// weights[p][k] over the words k where exemplar e has level 1; each exemplar-bit load serves
/// all the patches. `totals[p]` has padded_exemplars() entries.
void LockstepMaskedSumAll(const LockstepLayout& layout, const uint32_t* words, size_t num_words,
                          const float* const* weights, size_t num_patches, float* const* totals);

/// totals[i] += block sum for exemplar ids[i], i < num_lanes (ids padded with valid ids).
void LockstepAccumulateSurvivors(const LockstepLayout& layout, const int32_t* ids,
                                 size_t num_lanes, const uint32_t* words,
                                 const float* const* rows, size_t num_words, float* totals);

/// max(totals[0..n)), n >= 1 (the bail-out's current best, one vector max per lane group).
float LockstepMax(const float* totals, size_t n);

/// The first block's test of one patch (lanes = exemplars 0..n-1): writes the ids e with
/// best - totals[e] <= threshold (float) and their totals, compacted in order, padded with
/// kLanePadding zero entries; returns the number kept. One compare per lane group, no id input.
size_t LockstepCompactFirst(const float* totals, size_t n, float best, float threshold,
                            int32_t* ids, float* kept_totals);

/// Keeps lane i iff best - totals[i] <= threshold (float), compacting ids and totals in place
/// in lane order, padded with kLanePadding zero entries; returns the number kept.
size_t LockstepCompact(int32_t* ids, float* totals, size_t num_lanes, float best, float threshold);

/// out[i] = value for i < n: the kernels' E-double outputs (e.g. -infinity for discarded
/// exemplars), with full-width SIMD stores.
void FillDoubles(double* out, size_t n, double value);

/// out[i] = a[i] + b for i < n (exact double adds, as the scalar loop).
void AddToDoubles(const double* a, double b, double* out, size_t n);

/// out[i] = double(a[i]) for i < n (exact).
void WidenToDoubles(const float* a, double* out, size_t n);

}  // namespace ul::kernels

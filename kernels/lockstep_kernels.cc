// kernels/lockstep_kernels.cc
// Per-target SIMD lockstep accumulation and survivor compaction (see the header for the cost
// model; paper Sect. 5.6, SPEC sections 4 and 7).
#include "kernels/lockstep_kernels.h"

#include <algorithm>
#include <limits>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/lockstep_kernels.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using DU = hn::RebindToUnsigned<DF>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using VU = hn::Vec<DU>;
using VI = hn::Vec<DI>;

// Lane groups interleaved per tile: four independent add chains hide the add latency.
constexpr size_t kTile = 4;

HWY_ALIGN constexpr uint32_t kOneHot[16] = {1u << 0,  1u << 1,  1u << 2,  1u << 3,
                                            1u << 4,  1u << 5,  1u << 6,  1u << 7,
                                            1u << 8,  1u << 9,  1u << 10, 1u << 11,
                                            1u << 12, 1u << 13, 1u << 14, 1u << 15};

// Mask of the N consecutive exemplars from e0 (a multiple of N) in a 1-bit word-major row.
HWY_INLINE hn::Mask<DF> RowMask(DF df, const uint32_t* row, size_t e0) {
  if constexpr (hn::MaxLanes(DF()) >= 8) {
    // x86 is little-endian: the row's bytes hold the bits in exemplar order.
    return hn::LoadMaskBits(df, reinterpret_cast<const uint8_t*>(row) + e0 / 8);
  } else {
    const DU du;
    const VU w = hn::Set(du, row[e0 / 32] >> (e0 % 32));
    return hn::RebindMask(df, hn::TestBit(w, hn::Load(du, kOneHot)));
  }
}

// The word's term for each lane's level (nibble levels): an in-register table when the L
// level terms fit one vector, else a gather from the row.
HWY_INLINE VF LevelTerm(DF df, const float* row, VU level, uint32_t num_levels) {
  const VI idx = hn::BitCast(DI(), level);
  if (num_levels <= hn::Lanes(df)) {
    return hn::TableLookupLanes(hn::LoadU(df, row), hn::IndicesFromVec(df, idx));
  }
  return hn::GatherIndex(df, row, idx);
}

HWY_INLINE VF BitTerm(DF df, const float* row, hn::Mask<DF> bit) {
  return hn::IfThenElse(bit, hn::Set(df, row[1]), hn::Set(df, row[0]));
}

// ---- All exemplars, consecutive lanes (simd_full and the bail-outs' first block).
template <int kBits, size_t kGroups>
HWY_INLINE void AllTile(DF df, const LockstepLayout& lay, const uint32_t* words,
                        const float* const* rows, size_t n, size_t e0, const float* base,
                        float* totals) {
  const DU du;
  const size_t N = hn::Lanes(df);
  const hn::Rebind<uint8_t, DF> d8;
  VF acc[kGroups];
  size_t byte[kGroups];
  int nibble_shift[kGroups];
  for (size_t j = 0; j < kGroups; ++j) {
    acc[j] = hn::Zero(df);
    // Nibble layout (WordTermTables::WordMajor): N consecutive exemplars, N consecutive bytes.
    const size_t e = e0 + j * N;
    byte[j] = (e / 32) * 16 + e % 16;
    nibble_shift[j] = static_cast<int>(((e % 32) / 16) * 4);
  }
  for (size_t k = 0; k < n; ++k) {
    const uint32_t* row = lay.word_major + size_t{words[k]} * lay.wm_stride;
    const float* t = rows[k];
    for (size_t j = 0; j < kGroups; ++j) {
      if constexpr (kBits == 1) {
        acc[j] = hn::Add(acc[j], BitTerm(df, t, RowMask(df, row, e0 + j * N)));
      } else {
        const VU packed = hn::PromoteTo(du, hn::LoadU(d8, reinterpret_cast<const uint8_t*>(row) + byte[j]));
        const VU level = hn::And(hn::ShiftRightSame(packed, nibble_shift[j]), hn::Set(du, 15));
        acc[j] = hn::Add(acc[j], LevelTerm(df, t, level, lay.num_levels));
      }
    }
  }
  for (size_t j = 0; j < kGroups; ++j) {
    const size_t e = e0 + j * N;
    hn::StoreU(hn::Add(hn::LoadU(df, base + e), acc[j]), df, totals + e);
  }
}

template <int kBits>
void AccumulateAll(const LockstepLayout& lay, const uint32_t* words, const float* const* rows,
                   size_t n, const float* base, float* totals) {
  const DF df;
  const size_t N = hn::Lanes(df);
  const size_t groups = (lay.num_exemplars + N - 1) / N;
  size_t g = 0;
  for (; g + kTile <= groups; g += kTile) {
    AllTile<kBits, kTile>(df, lay, words, rows, n, g * N, base, totals);
  }
  for (; g < groups; ++g) AllTile<kBits, 1>(df, lay, words, rows, n, g * N, base, totals);
}

void LockstepAccumulateAllImpl(const LockstepLayout& lay, const uint32_t* words,
                               const float* const* rows, size_t n, const float* base,
                               float* totals) {
  if (lay.level_bits == 1) {
    AccumulateAll<1>(lay, words, rows, n, base, totals);
  } else {
    AccumulateAll<4>(lay, words, rows, n, base, totals);
  }
}

// ---- simd_full, 2 levels: one masked add per term, kP patches per exemplar-bit load.
template <size_t kGroups, size_t kP>
HWY_INLINE void MaskedSumTile(DF df, const LockstepLayout& lay, const uint32_t* words, size_t n,
                              const float* const* weights, size_t e0, float* const* totals) {
  const size_t N = hn::Lanes(df);
  VF acc[kGroups][kP];
  for (size_t j = 0; j < kGroups; ++j) {
    for (size_t p = 0; p < kP; ++p) acc[j][p] = hn::Zero(df);
  }
  for (size_t k = 0; k < n; ++k) {
    const uint32_t* row = lay.word_major + size_t{words[k]} * lay.wm_stride;
    hn::Mask<DF> bit[kGroups];
    for (size_t j = 0; j < kGroups; ++j) bit[j] = RowMask(df, row, e0 + j * N);
    for (size_t p = 0; p < kP; ++p) {
      const VF w = hn::Set(df, weights[p][k]);
      for (size_t j = 0; j < kGroups; ++j) acc[j][p] = hn::Add(acc[j][p], hn::IfThenElseZero(bit[j], w));
    }
  }
  for (size_t j = 0; j < kGroups; ++j) {
    for (size_t p = 0; p < kP; ++p) {
      float* out = totals[p] + e0 + j * N;
      hn::StoreU(hn::Add(hn::LoadU(df, out), acc[j][p]), df, out);
    }
  }
}

template <size_t kP>
void MaskedSumAll(const LockstepLayout& lay, const uint32_t* words, size_t n,
                  const float* const* weights, float* const* totals) {
  const DF df;
  const size_t N = hn::Lanes(df);
  // Accumulators: kGroups * kP vectors, within the register file of every target.
  constexpr size_t kGroups = kP >= 4 ? 2 : 4;
  const size_t groups = (lay.num_exemplars + N - 1) / N;
  size_t g = 0;
  for (; g + kGroups <= groups; g += kGroups) {
    MaskedSumTile<kGroups, kP>(df, lay, words, n, weights, g * N, totals);
  }
  for (; g < groups; ++g) MaskedSumTile<1, kP>(df, lay, words, n, weights, g * N, totals);
}

void LockstepMaskedSumAllImpl(const LockstepLayout& lay, const uint32_t* words, size_t n,
                              const float* const* weights, size_t num_patches,
                              float* const* totals) {
  switch (num_patches) {
    case 1: return MaskedSumAll<1>(lay, words, n, weights, totals);
    case 2: return MaskedSumAll<2>(lay, words, n, weights, totals);
    case 3: return MaskedSumAll<3>(lay, words, n, weights, totals);
    default: return MaskedSumAll<4>(lay, words, n, weights, totals);
  }
}

// ---- Compacted survivors of one patch: a 32-bit gather per word and lane group.
template <int kBits>
void AccumulateSurvivors(const LockstepLayout& lay, const int32_t* ids, size_t num_lanes,
                         const uint32_t* words, const float* const* rows, size_t n,
                         float* totals) {
  const DF df;
  const DU du;
  const DI di;
  const size_t N = hn::Lanes(df);
  for (size_t i = 0; i < num_lanes; i += N) {
    const VI id = hn::LoadU(di, ids + i);
    // The uint32 and shift of each lane's entry (WordTermTables::WordMajorSlot, vectorised).
    VI widx;
    VU sub;
    if constexpr (kBits == 1) {
      widx = hn::ShiftRight<5>(id);
      sub = hn::BitCast(du, hn::And(id, hn::Set(di, 31)));
    } else {
      const VI byte = hn::Add(hn::ShiftLeft<4>(hn::ShiftRight<5>(id)), hn::And(id, hn::Set(di, 15)));
      widx = hn::ShiftRight<2>(byte);
      sub = hn::BitCast(du, hn::Add(hn::ShiftLeft<3>(hn::And(byte, hn::Set(di, 3))),
                                    hn::ShiftLeft<2>(hn::And(hn::ShiftRight<4>(id), hn::Set(di, 1)))));
    }
    const VU bit = hn::Set(du, 1u) << sub;
    VF acc = hn::Zero(df);
    for (size_t k = 0; k < n; ++k) {
      const VU w = hn::GatherIndex(du, lay.word_major + size_t{words[k]} * lay.wm_stride, widx);
      if constexpr (kBits == 1) {
        acc = hn::Add(acc, BitTerm(df, rows[k], hn::RebindMask(df, hn::TestBit(w, bit))));
      } else {
        acc = hn::Add(acc, LevelTerm(df, rows[k], hn::And(w >> sub, hn::Set(du, 15)), lay.num_levels));
      }
    }
    hn::StoreU(hn::Add(hn::LoadU(df, totals + i), acc), df, totals + i);
  }
}

void LockstepAccumulateSurvivorsImpl(const LockstepLayout& lay, const int32_t* ids,
                                     size_t num_lanes, const uint32_t* words,
                                     const float* const* rows, size_t n, float* totals) {
  if (lay.level_bits == 1) {
    AccumulateSurvivors<1>(lay, ids, num_lanes, words, rows, n, totals);
  } else {
    AccumulateSurvivors<4>(lay, ids, num_lanes, words, rows, n, totals);
  }
}

float LockstepMaxImpl(const float* totals, size_t n) {
  const DF df;
  const size_t N = hn::Lanes(df);
  const VF neg_inf = hn::Set(df, -std::numeric_limits<float>::infinity());
  VF m0 = neg_inf, m1 = neg_inf;
  size_t i = 0;
  // Two chains halve the dependent max latency.
  for (; i + 2 * N <= n; i += 2 * N) {
    m0 = hn::Max(m0, hn::LoadU(df, totals + i));
    m1 = hn::Max(m1, hn::LoadU(df, totals + i + N));
  }
  for (; i < n; i += N) {
    const VF v = hn::LoadU(df, totals + i);
    m0 = hn::Max(m0, hn::IfThenElse(hn::FirstN(df, n - i), v, neg_inf));
  }
  return hn::GetLane(hn::MaxOfLanes(df, hn::Max(m0, m1)));
}

// ---- Bail-out test and compaction: one compare per lane group.
// Lanes past the survivors must stay valid ids for the next padded group: one vector of
// zeros after them. Returns `kept`.
size_t PadPastSurvivors(int32_t* ids, float* totals, size_t kept, size_t lanes) {
  std::fill(ids + kept, ids + kept + lanes, 0);
  std::fill(totals + kept, totals + kept + lanes, 0.0f);
  return kept;
}

size_t LockstepCompactImpl(int32_t* ids, float* totals, size_t num_lanes, float best,
                           float threshold) {
  const DF df;
  const DI di;
  const size_t N = hn::Lanes(df);
  const VF best_v = hn::Set(df, best), thr = hn::Set(df, threshold);
  size_t kept = 0;
  for (size_t i = 0; i < num_lanes; i += N) {
    const VI id = hn::LoadU(di, ids + i);
    const VF total = hn::LoadU(df, totals + i);
    auto keep = hn::Le(hn::Sub(best_v, total), thr);
    if (num_lanes - i < N) keep = hn::And(keep, hn::FirstN(df, num_lanes - i));
    if (hn::AllFalse(df, keep)) continue;
    // In place is safe: the stores land at or below lane i, whose lanes are already loaded.
    hn::CompressStore(id, hn::RebindMask(di, keep), di, ids + kept);
    kept += hn::CompressStore(total, keep, df, totals + kept);
  }
  return PadPastSurvivors(ids, totals, kept, N);
}

// ---- Output vectors (E doubles per patch): full-width stores instead of the baseline SSE2.
void FillDoublesImpl(double* out, size_t n, double value) {
  const hn::ScalableTag<double> dd;
  const size_t N = hn::Lanes(dd);
  const auto v = hn::Set(dd, value);
  size_t i = 0;
  for (; i + N <= n; i += N) hn::StoreU(v, dd, out + i);
  for (; i < n; ++i) out[i] = value;
}

void AddToDoublesImpl(const double* a, double b, double* out, size_t n) {
  const hn::ScalableTag<double> dd;
  const size_t N = hn::Lanes(dd);
  const auto v = hn::Set(dd, b);
  size_t i = 0;
  for (; i + N <= n; i += N) hn::StoreU(hn::Add(hn::LoadU(dd, a + i), v), dd, out + i);
  for (; i < n; ++i) out[i] = a[i] + b;
}

void WidenToDoublesImpl(const float* a, double* out, size_t n) {
  const hn::ScalableTag<double> dd;
  const hn::Rebind<float, decltype(dd)> df;
  const size_t N = hn::Lanes(dd);
  size_t i = 0;
  for (; i + N <= n; i += N) hn::StoreU(hn::PromoteTo(dd, hn::LoadU(df, a + i)), dd, out + i);
  for (; i < n; ++i) out[i] = a[i];
}

// ---- First-block test of one patch: lanes are exemplars 0..n-1, ids made here (no copy in).
size_t LockstepCompactFirstImpl(const float* totals, size_t n, float best, float threshold,
                                int32_t* ids, float* kept_totals) {
  const DF df;
  const DI di;
  const size_t N = hn::Lanes(df);
  const VF best_v = hn::Set(df, best), thr = hn::Set(df, threshold);
  size_t kept = 0;
  for (size_t i = 0; i < n; i += N) {
    const VF total = hn::LoadU(df, totals + i);
    auto keep = hn::Le(hn::Sub(best_v, total), thr);
    if (n - i < N) keep = hn::And(keep, hn::FirstN(df, n - i));
    if (hn::AllFalse(df, keep)) continue;  // the usual case after the first block
    hn::CompressStore(hn::Iota(di, static_cast<int32_t>(i)), hn::RebindMask(di, keep), di, ids + kept);
    kept += hn::CompressStore(total, keep, df, kept_totals + kept);
  }
  return PadPastSurvivors(ids, kept_totals, kept, N);
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {

HWY_EXPORT(LockstepAccumulateAllImpl);
HWY_EXPORT(LockstepMaskedSumAllImpl);
HWY_EXPORT(LockstepAccumulateSurvivorsImpl);
HWY_EXPORT(LockstepCompactImpl);
HWY_EXPORT(LockstepMaxImpl);
HWY_EXPORT(LockstepCompactFirstImpl);
HWY_EXPORT(FillDoublesImpl);
HWY_EXPORT(AddToDoublesImpl);
HWY_EXPORT(WidenToDoublesImpl);

void FillDoubles(double* out, size_t n, double value) {
  HWY_DYNAMIC_DISPATCH(FillDoublesImpl)(out, n, value);
}

void AddToDoubles(const double* a, double b, double* out, size_t n) {
  HWY_DYNAMIC_DISPATCH(AddToDoublesImpl)(a, b, out, n);
}

void WidenToDoubles(const float* a, double* out, size_t n) {
  HWY_DYNAMIC_DISPATCH(WidenToDoublesImpl)(a, out, n);
}

size_t LockstepCompactFirst(const float* totals, size_t n, float best, float threshold,
                            int32_t* ids, float* kept_totals) {
  return HWY_DYNAMIC_DISPATCH(LockstepCompactFirstImpl)(totals, n, best, threshold, ids, kept_totals);
}

float LockstepMax(const float* totals, size_t n) {
  return HWY_DYNAMIC_DISPATCH(LockstepMaxImpl)(totals, n);
}

LockstepLayout MakeLockstepLayout(const WordTermTables& t) {
  return {t.word_major(), t.wm_stride(), t.level_bits(), t.num_levels(), t.num_exemplars()};
}

void LockstepAccumulateAll(const LockstepLayout& layout, const uint32_t* words,
                           const float* const* rows, size_t num_words, const float* base,
                           float* totals) {
  HWY_DYNAMIC_DISPATCH(LockstepAccumulateAllImpl)(layout, words, rows, num_words, base, totals);
}

void LockstepMaskedSumAll(const LockstepLayout& layout, const uint32_t* words, size_t num_words,
                          const float* const* weights, size_t num_patches, float* const* totals) {
  HWY_DYNAMIC_DISPATCH(LockstepMaskedSumAllImpl)(layout, words, num_words, weights, num_patches,
                                                 totals);
}

void LockstepAccumulateSurvivors(const LockstepLayout& layout, const int32_t* ids,
                                 size_t num_lanes, const uint32_t* words,
                                 const float* const* rows, size_t num_words, float* totals) {
  HWY_DYNAMIC_DISPATCH(LockstepAccumulateSurvivorsImpl)(layout, ids, num_lanes, words, rows,
                                                        num_words, totals);
}

size_t LockstepCompact(int32_t* ids, float* totals, size_t num_lanes, float best, float threshold) {
  return HWY_DYNAMIC_DISPATCH(LockstepCompactImpl)(ids, totals, num_lanes, best, threshold);
}

}  // namespace ul::kernels
#endif  // HWY_ONCE

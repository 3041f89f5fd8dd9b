// kernels/centre_distances.cc
// Highway kernels of squared distances from one feature to vocabulary centres (SPEC section 2,
// step 6): listed centres (lanes are dimensions, one horizontal sum per centre) and the full scan
// over transposed blocks (lanes are centres).
#include "kernels/centre_distances.h"

#include <algorithm>
#include <limits>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/centre_distances.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// One (q, row) pair: the only arithmetic of both entry points, so a pair's bits do not depend
// on which entry point or which position computed it. stride / N whole vectors (stride is a
// multiple of 16 >= every x86 lane count). Cost: stride / N loads, subtracts and FMAs plus one
// horizontal sum; the pairs of one call are independent, so out-of-order execution overlaps them.
HWY_INLINE float PairSquaredDistance(const float* HWY_RESTRICT q, const float* HWY_RESTRICT row,
                                     size_t stride) {
  const hn::ScalableTag<float> df;
  const size_t N = hn::Lanes(df);
  auto acc = hn::Zero(df);
  for (size_t k = 0; k < stride; k += N) {
    const auto diff = hn::Sub(hn::LoadU(df, q + k), hn::LoadU(df, row + k));
    acc = hn::MulAdd(diff, diff, acc);
  }
  return hn::GetLane(hn::SumOfLanes(df, acc));
}

// The 35-d features' padded stride (48 floats) with the query held in registers across the
// pairs and the loop over k unrolled: the same loads, subtracts, FMAs and horizontal sum per
// pair as PairSquaredDistance, so the same bits; only the reloads of q and the loop overhead go.
template <size_t kStride>
HWY_INLINE void SquaredDistancesFixed(const float* HWY_RESTRICT q, const float* HWY_RESTRICT rows,
                                      const uint32_t* HWY_RESTRICT ids, size_t n, float* HWY_RESTRICT out) {
  const hn::ScalableTag<float> df;
  constexpr size_t N = hn::MaxLanes(decltype(df)());  // x86 targets: the lane count
  constexpr size_t vectors = kStride / N;
  hn::Vec<decltype(df)> qv[vectors];
  for (size_t v = 0; v < vectors; ++v) qv[v] = hn::LoadU(df, q + v * N);
  for (size_t i = 0; i < n; ++i) {
    const float* HWY_RESTRICT row = rows + size_t{ids[i]} * kStride;
    auto acc = hn::Zero(df);
    for (size_t v = 0; v < vectors; ++v) {
      const auto diff = hn::Sub(qv[v], hn::LoadU(df, row + v * N));
      acc = hn::MulAdd(diff, diff, acc);
    }
    out[i] = hn::GetLane(hn::SumOfLanes(df, acc));
  }
}

#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
// The 48-float stride with values only in elements 0-39 (35-d features) on the AVX-512 targets,
// in 256-bit halves with the bits of the 512-bit path. Lane j of SquaredDistancesFixed's 512-bit
// accumulator is the FMA chain over elements j, 16 + j, 32 + j: its lanes 0-7 are the chain over
// elements 0-7, 16-23, 32-39 (`lo` here), its lanes 8-15 the chain over 8-15, 24-31, 40-47
// (`hi`), where 40-47 are zero in q and the row: that FMA adds +0 to a sum >= +0, exactly
// nothing, and is left out. SumOfLanes (_mm512_reduce_add_ps) then adds upper + lower 256
// bits, upper + lower 128, lanes (0 + 2) and (1 + 3), then those two: the same additions here,
// in the same pairs. Why: 512-bit operations issue on two ports, 256-bit ones on three, the
// sum starts without the 512-to-256 extract and one FMA goes. Cost per pair: 5 loads, 5
// subtracts, 5 FMAs, 3 adds, 2 shuffles and a scalar add on three ports, against 3 + 3 + 3 of
// 512 bits, 4 adds and 4 shuffles on two (~10% off the KITTI word look-up; all six halves, for
// any 48-float data, measured slower than the 512-bit path, so that case keeps it).
HWY_INLINE void SquaredDistancesFirst40InHalves(const float* HWY_RESTRICT q, const float* HWY_RESTRICT rows,
                                                const uint32_t* HWY_RESTRICT ids, size_t n,
                                                float* HWY_RESTRICT out) {
  constexpr size_t kStride = PaddedCentreDim(35);
  static_assert(kStride == 48);
  const hn::Full256<float> d8;
  const hn::Full256<double> d64;  // 64-bit lanes: two floats moved as one (bit-exact)
  const hn::Full128<float> d4;
  const auto q0 = hn::LoadU(d8, q), q1 = hn::LoadU(d8, q + 8), q2 = hn::LoadU(d8, q + 16);
  const auto q3 = hn::LoadU(d8, q + 24), q4 = hn::LoadU(d8, q + 32);
  // hi + lo of one pair: the 512-bit accumulator's upper and lower 256 bits added.
  const auto sum8 = [&](uint32_t id) {
    const float* HWY_RESTRICT row = rows + size_t{id} * kStride;
    const auto e0 = hn::Sub(q0, hn::LoadU(d8, row)), e1 = hn::Sub(q1, hn::LoadU(d8, row + 8));
    const auto e2 = hn::Sub(q2, hn::LoadU(d8, row + 16)), e3 = hn::Sub(q3, hn::LoadU(d8, row + 24));
    const auto e4 = hn::Sub(q4, hn::LoadU(d8, row + 32));
    const auto lo = hn::MulAdd(e4, e4, hn::MulAdd(e2, e2, hn::MulAdd(e0, e0, hn::Zero(d8))));
    const auto hi = hn::MulAdd(e3, e3, hn::MulAdd(e1, e1, hn::Zero(d8)));
    return hn::Add(hi, lo);
  };
  size_t i = 0;
  // Eight pairs at a time, reduced transposed: the same three levels of additions in the same
  // pairs (s[j] + s[j + 4], then t[j] + t[j + 2], then u[0] + u[1]; IEEE addition commutes), so
  // the same bits, but 14 shuffles and 7 adds for eight pairs instead of 24 and 24, and one store.
  for (; i + 8 <= n; i += 8) {
    hn::Vec<decltype(d8)> s[8];
    for (size_t j = 0; j < 8; ++j) s[j] = sum8(ids[i + j]);
    // Level 1, 128-bit halves: t_jk = [pair j's 4 sums | pair k's 4 sums].
    const auto level1 = [&](size_t j, size_t k) {
      return hn::Add(hn::ConcatLowerLower(d8, s[k], s[j]), hn::ConcatUpperUpper(d8, s[k], s[j]));
    };
    const auto t04 = level1(0, 4), t15 = level1(1, 5), t26 = level1(2, 6), t37 = level1(3, 7);
    // Level 2, 64-bit lanes within each block: u = [a.01 + a.23, b.01 + b.23] per block.
    const auto level2 = [&](decltype(t04) a, decltype(t04) b) {
      const auto a64 = hn::BitCast(d64, a), b64 = hn::BitCast(d64, b);
      return hn::Add(hn::BitCast(d8, hn::InterleaveLower(d64, a64, b64)),
                     hn::BitCast(d8, hn::InterleaveUpper(d64, a64, b64)));
    };
    const auto u0145 = level2(t04, t15), u2367 = level2(t26, t37);  // blocks: pairs (0, 1 | 4, 5), (2, 3 | 6, 7)
    // Level 3, even + odd lanes per block: pairs 0-3 | 4-7, in order.
    const hn::Vec<decltype(d8)> even{_mm256_shuffle_ps(u0145.raw, u2367.raw, _MM_SHUFFLE(2, 0, 2, 0))};
    const hn::Vec<decltype(d8)> odd{_mm256_shuffle_ps(u0145.raw, u2367.raw, _MM_SHUFFLE(3, 1, 3, 1))};
    hn::StoreU(hn::Add(even, odd), d8, out + i);
  }
  for (; i < n; ++i) {
    const auto s8 = sum8(ids[i]);
    const auto sum4 = hn::Add(hn::UpperHalf(d4, s8), hn::LowerHalf(d4, s8));
    const auto sum2 = hn::Add(sum4, hn::Shuffle1032(sum4));  // lanes 0 + 2 and 1 + 3
    out[i] = hn::GetLane(sum2) + hn::ExtractLane(sum2, 1);
  }
}
#endif

void SquaredDistancesImpl(const float* HWY_RESTRICT q, const float* HWY_RESTRICT rows, size_t stride, size_t dim,
                          const uint32_t* HWY_RESTRICT ids, size_t n, float* HWY_RESTRICT out) {
  if (stride == PaddedCentreDim(35)) {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
    if (dim <= 40) {  // elements 40-47 are padding (the 35-d features)
      SquaredDistancesFirst40InHalves(q, rows, ids, n, out);
    } else {
      SquaredDistancesFixed<PaddedCentreDim(35)>(q, rows, ids, n, out);
    }
#else
    (void)dim;
    SquaredDistancesFixed<PaddedCentreDim(35)>(q, rows, ids, n, out);
#endif
    return;
  }
  for (size_t i = 0; i < n; ++i) out[i] = PairSquaredDistance(q, rows + size_t{ids[i]} * stride, stride);
}

void SquaredDistancesAllImpl(const float* HWY_RESTRICT q, const float* HWY_RESTRICT rows, size_t stride,
                             size_t n, float* HWY_RESTRICT out) {
  for (size_t i = 0; i < n; ++i) out[i] = PairSquaredDistance(q, rows + i * stride, stride);
}

// Lanes are the 16 centres of a block (16 / N vectors per block). Four accumulators over k mod 4
// cut the FMA dependency chain to dim / 4, so the loop runs at load/FMA throughput.
float SquaredDistancesBlockedImpl(const float* HWY_RESTRICT q, const float* HWY_RESTRICT blocks, size_t dim,
                                  size_t num_blocks, float* HWY_RESTRICT out) {
  const hn::ScalableTag<float> df;
  const size_t N = hn::Lanes(df);
  constexpr size_t kB = kCentreAlignFloats;
  auto nearest = hn::Set(df, std::numeric_limits<float>::infinity());
  for (size_t b = 0; b < num_blocks; ++b) {
    const float* HWY_RESTRICT block = blocks + b * dim * kB;
    for (size_t j = 0; j < kB; j += N) {
      auto acc0 = hn::Zero(df), acc1 = hn::Zero(df), acc2 = hn::Zero(df), acc3 = hn::Zero(df);
      size_t k = 0;
      for (; k + 4 <= dim; k += 4) {
        const auto d0 = hn::Sub(hn::Set(df, q[k]), hn::LoadU(df, block + k * kB + j));
        const auto d1 = hn::Sub(hn::Set(df, q[k + 1]), hn::LoadU(df, block + (k + 1) * kB + j));
        const auto d2 = hn::Sub(hn::Set(df, q[k + 2]), hn::LoadU(df, block + (k + 2) * kB + j));
        const auto d3 = hn::Sub(hn::Set(df, q[k + 3]), hn::LoadU(df, block + (k + 3) * kB + j));
        acc0 = hn::MulAdd(d0, d0, acc0);
        acc1 = hn::MulAdd(d1, d1, acc1);
        acc2 = hn::MulAdd(d2, d2, acc2);
        acc3 = hn::MulAdd(d3, d3, acc3);
      }
      for (; k < dim; ++k) {
        const auto d0 = hn::Sub(hn::Set(df, q[k]), hn::LoadU(df, block + k * kB + j));
        acc0 = hn::MulAdd(d0, d0, acc0);
      }
      const auto sum = hn::Add(hn::Add(acc0, acc1), hn::Add(acc2, acc3));
      nearest = hn::Min(nearest, sum);
      hn::StoreU(sum, df, out + b * kB + j);
    }
  }
  return hn::GetLane(hn::MinOfLanes(df, nearest));
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(SquaredDistancesImpl);
HWY_EXPORT(SquaredDistancesAllImpl);
HWY_EXPORT(SquaredDistancesBlockedImpl);

void SquaredDistances(const float* q, const float* rows, size_t stride, size_t dim, const uint32_t* ids,
                      size_t n, float* out) {
  HWY_DYNAMIC_DISPATCH(SquaredDistancesImpl)(q, rows, stride, dim, ids, n, out);
}

void SquaredDistancesAll(const float* q, const float* rows, size_t stride, size_t n, float* out) {
  HWY_DYNAMIC_DISPATCH(SquaredDistancesAllImpl)(q, rows, stride, n, out);
}

float SquaredDistancesBlocked(const float* q, const float* blocks, size_t dim, size_t num_blocks, float* out) {
  return HWY_DYNAMIC_DISPATCH(SquaredDistancesBlockedImpl)(q, blocks, dim, num_blocks, out);
}

float SquaredDistancesBlockedRef(const float* q, const float* blocks, size_t dim, size_t num_blocks, float* out) {
  float nearest = std::numeric_limits<float>::infinity();
  for (size_t b = 0; b < num_blocks; ++b) {
    for (size_t j = 0; j < kCentreAlignFloats; ++j) {
      float sum = 0.0f;
      for (size_t k = 0; k < dim; ++k) {
        const float diff = q[k] - blocks[(b * dim + k) * kCentreAlignFloats + j];
        sum += diff * diff;
      }
      out[b * kCentreAlignFloats + j] = sum;
      nearest = std::min(nearest, sum);
    }
  }
  return nearest;
}

void SquaredDistancesRef(const float* q, const float* rows, size_t stride, const uint32_t* ids, size_t n,
                         float* out) {
  for (size_t i = 0; i < n; ++i) {
    const float* row = rows + (ids != nullptr ? size_t{ids[i]} : i) * stride;
    float sum = 0.0f;
    for (size_t k = 0; k < stride; ++k) {
      const float diff = q[k] - row[k];
      sum += diff * diff;
    }
    out[i] = sum;
  }
}
}  // namespace ul::kernels
#endif

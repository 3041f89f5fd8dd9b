// engine/mrf/scan_polar.cc
// glibc's atan2f, and the range and slope, in Highway lanes (see scan_polar.h). The scan
// mesh's rings, sector and triangle order all follow from these values
// (engine/mrf/temporal_links.cc), so they must be the scalar code's to the bit; atan2f alone
// was ~12% of ScanScene::Build (120k calls a KITTI scan, ~9 ns each, many of them branch
// misses between the five reductions), the two square roots and the division ~5%.
//
// Cost model per point (AVX-512, 16 lanes a vector): 3 scalar float copies out of the 16-byte
// point, 3 divisions (y / x, atanf's reduction, z / rho) and 2 square roots (each ~1/16th of a
// scalar one's throughput cost), ~20 multiplies and adds, ~15 selects and ~10 integer
// compares, 12 bytes stored: a few cycles a point against ~40 for the scalar calls.

#include "engine/mrf/scan_polar.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

// glibc's atanf is compiled without FMA; a contracted a * b + c would round once and differ.
#pragma GCC optimize("fp-contract=off")

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/mrf/scan_polar.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::mrf::internal {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// The constants of glibc 2.36's sysdeps/ieee754/flt-32 e_atan2f.c and s_atanf.c, as the
// library's machine code loads them (bit patterns read from its .rodata).
constexpr float F(uint32_t bits) { return std::bit_cast<float>(bits); }
constexpr float kAtanHi[4] = {F(0x3eed6338), F(0x3f490fda), F(0x3f7b985e), F(0x3fc90fda)};
constexpr float kAtanLo[4] = {F(0x31ac3769), F(0x33222168), F(0x33140fb4), F(0x33a22168)};
// Even terms aT[0], aT[2], ..., aT[10]; odd terms aT[9] and the negated aT[7], ..., aT[1]
// (the library subtracts those).
constexpr float kEven[6] = {F(0x3eaaaaab), F(0x3e124925), F(0x3dba2e6e),
                            F(0x3d886b35), F(0x3d4bda59), F(0x3c8569d7)};
constexpr float kOdd9 = F(0xbd15a221);
constexpr float kOddNeg[4] = {F(0x3e4ccccd), F(0x3de38e38), F(0x3d9d8795), F(0x3d6ef16b)};
constexpr float kPiF = F(0x40490fdb);
constexpr float kMinusPiLo = F(0x33bbbd2e);  // -pi_lo: atan2f adds it where fdlibm subtracts pi_lo

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
using DI = hn::RebindToSigned<D>;
using VI = hn::Vec<DI>;

// atanf(t) for t in [2^-29, 2^25) (non-negative): fdlibm's reduction by |t| (< 7/16: none; < 11/16:
// (2t - 1) / (2 + t); < 19/16: (t - 1) / (t + 1); < 39/16: (t - 1.5) / (1 + 1.5 t); else
// -1 / t), selected per lane into one numerator and denominator (t / 1 = t exactly), then the
// polynomial in the library's order.
HWY_INLINE V AtanfOfNonNegative(D d, V t) {
  const DI di;
  const VI it = hn::BitCast(di, t);
  const auto id_none = hn::RebindMask(d, hn::Lt(it, hn::Set(di, 0x3ee00000)));
  const auto id0 = hn::RebindMask(d, hn::Lt(it, hn::Set(di, 0x3f300000)));
  const auto id1 = hn::RebindMask(d, hn::Lt(it, hn::Set(di, 0x3f980000)));
  const auto id2 = hn::RebindMask(d, hn::Lt(it, hn::Set(di, 0x401c0000)));
  const V one = hn::Set(d, 1.0f), one_half = hn::Set(d, 1.5f);
  const V num = hn::IfThenElse(
      id_none, t,
      hn::IfThenElse(id0, hn::Sub(hn::Add(t, t), one),
                     hn::IfThenElse(id1, hn::Sub(t, one),
                                    hn::IfThenElse(id2, hn::Sub(t, one_half), hn::Set(d, -1.0f)))));
  const V den = hn::IfThenElse(
      id_none, one,
      hn::IfThenElse(id0, hn::Add(t, hn::Set(d, 2.0f)),
                     hn::IfThenElse(id1, hn::Add(t, one),
                                    hn::IfThenElse(id2, hn::Add(hn::Mul(t, one_half), one), t))));
  const auto pick = [&](const float* c) {  // c[id] for the lanes with id 0..3
    return hn::IfThenElse(
        id0, hn::Set(d, c[0]),
        hn::IfThenElse(id1, hn::Set(d, c[1]), hn::IfThenElse(id2, hn::Set(d, c[2]), hn::Set(d, c[3]))));
  };
  const V x = hn::Div(num, den);
  const V z = hn::Mul(x, x);
  const V w = hn::Mul(z, z);
  V s1 = hn::Mul(hn::Set(d, kEven[5]), w);
  for (int k = 4; k >= 1; --k) s1 = hn::Mul(hn::Add(s1, hn::Set(d, kEven[k])), w);
  s1 = hn::Mul(hn::Add(s1, hn::Set(d, kEven[0])), z);
  V s2 = hn::Mul(hn::Set(d, kOdd9), w);
  for (int k = 3; k >= 0; --k) s2 = hn::Mul(hn::Sub(s2, hn::Set(d, kOddNeg[k])), w);
  const V r = hn::Mul(hn::Add(s1, s2), x);
  const V reduced = hn::Sub(pick(kAtanHi), hn::Sub(hn::Sub(r, pick(kAtanLo)), x));
  return hn::IfThenElse(id_none, hn::Sub(x, r), reduced);
}

// z over the horizontal range rho, NaN where rho is 0 (as SlopeOf in temporal_links.cc).
float ScalarSlope(const io::LidarPoint& p) {
  const float rho = std::sqrt(p.x * p.x + p.y * p.y);
  return rho > 0.0f ? p.z / rho : std::numeric_limits<float>::quiet_NaN();
}

void ScanPolarImpl(const io::LidarPoint* HWY_RESTRICT points, size_t n, float* HWY_RESTRICT az,
                   float* HWY_RESTRICT range, float* HWY_RESTRICT slope) {
  const D d;
  const DI di;
  constexpr size_t kMax = hn::MaxLanes(D());
  const size_t N = hn::Lanes(d);
  HWY_ALIGN float xs[kMax], ys[kMax], zs[kMax];
  size_t k = 0;
  for (; k + N <= n; k += N) {
    for (size_t l = 0; l < N; ++l) {
      xs[l] = points[k + l].x, ys[l] = points[k + l].y, zs[l] = points[k + l].z;
    }
    const V x = hn::Load(d, xs), y = hn::Load(d, ys), z = hn::Load(d, zs);
    // Sqrt and Div round as the scalar sqrtss / divss do; the sums in the scalar order.
    const V rho2 = hn::Add(hn::Mul(x, x), hn::Mul(y, y));
    const V rho = hn::Sqrt(rho2);
    hn::StoreU(hn::Sqrt(hn::Add(rho2, hn::Mul(z, z))), d, range + k);
    hn::StoreU(hn::IfThenElse(hn::Lt(hn::Zero(d), rho), hn::Div(z, rho), hn::Set(d, std::numeric_limits<float>::quiet_NaN())), d,
               slope + k);
    const VI hx = hn::BitCast(di, x), hy = hn::BitCast(di, y);
    const VI abs_mask = hn::Set(di, 0x7fffffff);
    const VI ix = hn::And(hx, abs_mask), iy = hn::And(hy, abs_mask);
    const V t = hn::Abs(hn::Div(y, x));
    const VI it = hn::BitCast(di, t);
    const VI inf = hn::Set(di, 0x7f800000);
    // Lanes the library treats apart (or where |y / x| leaves atanf's common range).
    const auto special = hn::Or(
        hn::Or(hn::Or(hn::Lt(inf, hn::Add(ix, hn::Set(di, 1))), hn::Lt(inf, hn::Add(iy, hn::Set(di, 1)))),
               hn::Or(hn::Eq(hx, hn::Set(di, 0x3f800000)),
                      hn::Or(hn::Eq(ix, hn::Zero(di)), hn::Eq(iy, hn::Zero(di))))),
        hn::Or(hn::Lt(it, hn::Set(di, 0x31000000)), hn::Lt(hn::Set(di, 0x4bffffff), it)));
    if (!hn::AllFalse(di, special)) {
      for (size_t l = 0; l < N; ++l) az[k + l] = std::atan2(ys[l], xs[l]);
      continue;
    }
    // Here |y / x| < 2^25 and >= 2^-29, so (iy - ix) >> 23 is within atan2f's +-60.
    const V a = AtanfOfNonNegative(d, t);
    const auto y_neg = hn::RebindMask(d, hn::Lt(hy, hn::Zero(di)));
    const auto x_neg = hn::RebindMask(d, hn::Lt(hx, hn::Zero(di)));
    const V pi = hn::Set(d, kPiF), back = hn::Add(a, hn::Set(d, kMinusPiLo));
    // m = 0: a; 1: -a; 2: pi - (a - pi_lo); 3: (a - pi_lo) - pi.
    const V left = hn::IfThenElse(y_neg, hn::Sub(back, pi), hn::Sub(pi, back));
    const V right = hn::IfThenElse(y_neg, hn::Neg(a), a);
    hn::StoreU(hn::IfThenElse(x_neg, left, right), d, az + k);
  }
  for (; k < n; ++k) {
    const io::LidarPoint& p = points[k];
    az[k] = std::atan2(p.y, p.x);
    range[k] = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    slope[k] = ScalarSlope(p);
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::mrf::internal
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::mrf {
namespace internal {
HWY_EXPORT(ScanPolarImpl);
}  // namespace internal

void ScanPolar(std::span<const io::LidarPoint> points, float* az, float* range, float* slope) {
  HWY_DYNAMIC_DISPATCH(internal::ScanPolarImpl)(points.data(), points.size(), az, range, slope);
}

}  // namespace ul::mrf
#endif  // HWY_ONCE

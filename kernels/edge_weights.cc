// kernels/edge_weights.cc
// Highway kernel of the FH grid-graph edge weights (front end step 1, Felzenszwalb &
// Huttenlocher 2004): lanes are pixels of one row, the three colour planes are separate arrays.
#include "kernels/edge_weights.h"

#include <cmath>

// GCC contracts a * b + c into a fused multiply-add in C++ whenever the target has FMA (AVX2,
// AVX-512), which rounds once instead of twice; the reference, compiled for baseline x86-64,
// cannot. Contraction is off for this file so that every target gives the reference's bits.
#pragma GCC optimize("fp-contract=off")

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/edge_weights.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void EdgeWeightsImpl(const float* HWY_RESTRICT a0, const float* HWY_RESTRICT a1,
                     const float* HWY_RESTRICT a2, const float* HWY_RESTRICT b0,
                     const float* HWY_RESTRICT b1, const float* HWY_RESTRICT b2, size_t n,
                     float* HWY_RESTRICT out) {
  const hn::ScalableTag<float> df;
  const size_t N = hn::Lanes(df);
  size_t i = 0;
  for (; i + N <= n; i += N) {
    const auto d0 = hn::Sub(hn::LoadU(df, a0 + i), hn::LoadU(df, b0 + i));
    const auto d1 = hn::Sub(hn::LoadU(df, a1 + i), hn::LoadU(df, b1 + i));
    const auto d2 = hn::Sub(hn::LoadU(df, a2 + i), hn::LoadU(df, b2 + i));
    // Mul then Add, never MulAdd: a fused multiply-add rounds differently from the reference.
    const auto sum = hn::Add(hn::Add(hn::Mul(d0, d0), hn::Mul(d1, d1)), hn::Mul(d2, d2));
    hn::StoreU(hn::Sqrt(sum), df, out + i);
  }
  for (; i < n; ++i) out[i] = EdgeWeightScalar(a0[i] - b0[i], a1[i] - b1[i], a2[i] - b2[i]);
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(EdgeWeightsImpl);

void EdgeWeights(const float* a0, const float* a1, const float* a2, const float* b0,
                 const float* b1, const float* b2, size_t n, float* out) {
  HWY_DYNAMIC_DISPATCH(EdgeWeightsImpl)(a0, a1, a2, b0, b1, b2, n, out);
}

float EdgeWeightScalar(float d0, float d1, float d2) {
  const float s0 = d0 * d0, s1 = d1 * d1, s2 = d2 * d2;
  return std::sqrt((s0 + s1) + s2);
}

void EdgeWeightsRef(const float* a0, const float* a1, const float* a2, const float* b0,
                    const float* b1, const float* b2, size_t n, float* out) {
  for (size_t i = 0; i < n; ++i) out[i] = EdgeWeightScalar(a0[i] - b0[i], a1[i] - b1[i], a2[i] - b2[i]);
}
}  // namespace ul::kernels
#endif

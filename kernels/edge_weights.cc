// kernels/edge_weights.cc
// Highway kernel of the FH grid-graph edge weights (front end step 1, Felzenszwalb &
// Huttenlocher 2004): lanes are pixels of one row, the three colour planes are separate arrays.
#include "kernels/edge_weights.h"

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
                     float scale, uint16_t* HWY_RESTRICT out) {
  const hn::ScalableTag<float> df;
  const hn::Rebind<int32_t, decltype(df)> di;
  const hn::Rebind<uint16_t, decltype(df)> du16;
  const size_t N = hn::Lanes(df);
  const auto vscale = hn::Set(df, scale);
  const auto half = hn::Set(df, 0.5f);
  size_t i = 0;
  for (; i + N <= n; i += N) {
    const auto d0 = hn::Sub(hn::LoadU(df, a0 + i), hn::LoadU(df, b0 + i));
    const auto d1 = hn::Sub(hn::LoadU(df, a1 + i), hn::LoadU(df, b1 + i));
    const auto d2 = hn::Sub(hn::LoadU(df, a2 + i), hn::LoadU(df, b2 + i));
    // Mul then Add, never MulAdd: a fused multiply-add rounds differently from the reference.
    const auto sum = hn::Add(hn::Add(hn::Mul(d0, d0), hn::Mul(d1, d1)), hn::Mul(d2, d2));
    const auto w = hn::Add(hn::Mul(hn::Sqrt(sum), vscale), half);
    // Weights are >= 0.5 and < 65536, so truncation and the saturating demotion are exact.
    hn::StoreU(hn::DemoteTo(du16, hn::ConvertTo(di, w)), du16, out + i);
  }
  for (; i < n; ++i) out[i] = EdgeWeightScalar(a0[i] - b0[i], a1[i] - b1[i], a2[i] - b2[i], scale);
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(EdgeWeightsImpl);

void EdgeWeights(const float* a0, const float* a1, const float* a2, const float* b0,
                 const float* b1, const float* b2, size_t n, float scale, uint16_t* out) {
  HWY_DYNAMIC_DISPATCH(EdgeWeightsImpl)(a0, a1, a2, b0, b1, b2, n, scale, out);
}

void EdgeWeightsRef(const float* a0, const float* a1, const float* a2, const float* b0,
                    const float* b1, const float* b2, size_t n, float scale, uint16_t* out) {
  for (size_t i = 0; i < n; ++i) {
    out[i] = EdgeWeightScalar(a0[i] - b0[i], a1[i] - b1[i], a2[i] - b2[i], scale);
  }
}
}  // namespace ul::kernels
#endif

// kernels/class_posterior.cc
// Highway kernels of the class posterior's sums (SPEC section 3, eqs. 1 and 4): the maximum
// log-likelihood and per-class sums of exp(log-likelihood - shift), lanes = exemplars.
#include "kernels/class_posterior.h"

#include <algorithm>
#include <cmath>
#include <limits>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/class_posterior.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"
#include "hwy/contrib/math/math-inl.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<double>;
constexpr size_t kGroup = 8;  // class accumulators per pass, held in registers

double MaxOfDoublesImpl(const double* HWY_RESTRICT x, size_t n) {
  const DF d;
  const size_t N = hn::Lanes(d);
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  auto peak = hn::Set(d, kNegInf);
  size_t i = 0;
  for (; i + N <= n; i += N) peak = hn::Max(peak, hn::LoadU(d, x + i));
  double result = hn::GetLane(hn::MaxOfLanes(d, peak));
  for (; i < n; ++i) result = std::max(result, x[i]);
  return result;
}

// Adds exp(v - shift) of one vector to the accumulators of classes first .. first + G - 1.
template <size_t G, class V, class VI>
HWY_INLINE void AddToClasses(DF d, V log_lik, VI cls, V shift, uint16_t first, V* acc) {
  const hn::Rebind<int64_t, DF> di;
  const V e = hn::Exp(d, hn::Sub(log_lik, shift));
  for (size_t j = 0; j < G; ++j) {
    const auto in_class = hn::RebindMask(d, hn::Eq(cls, hn::Set(di, static_cast<int64_t>(first + j))));
    acc[j] = hn::IfThenElse(in_class, hn::Add(acc[j], e), acc[j]);  // one masked add on AVX-512
  }
}

// One pass over the exemplars for G <= kGroup classes starting at `first`.
template <size_t G>
void ClassGroupSums(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n, double shift,
                    uint16_t first, double* HWY_RESTRICT sums) {
  const DF d;
  const hn::Rebind<int64_t, DF> di;
  const hn::Rebind<int32_t, DF> di32;
  const hn::Rebind<uint16_t, DF> du16;
  const size_t N = hn::Lanes(d);
  const auto vshift = hn::Set(d, shift);
  using V = hn::Vec<DF>;
  V acc[G];
  for (size_t j = 0; j < G; ++j) acc[j] = hn::Zero(d);
  const auto widen = [&](const uint16_t* c) { return hn::PromoteTo(di, hn::PromoteTo(di32, hn::LoadU(du16, c))); };
  size_t i = 0;
  for (; i + N <= n; i += N) AddToClasses<G>(d, hn::LoadU(d, log_lik + i), widen(cls + i), vshift, first, acc);
  if (i < n) {
    // The tail through the same vector code: padding at -infinity adds exp(-inf) = 0.
    HWY_ALIGN double tail_ll[hn::MaxLanes(d)];
    HWY_ALIGN uint16_t tail_cls[hn::MaxLanes(d)];
    for (size_t t = 0; t < N; ++t) {
      tail_ll[t] = i + t < n ? log_lik[i + t] : -std::numeric_limits<double>::infinity();
      tail_cls[t] = i + t < n ? cls[i + t] : first;
    }
    AddToClasses<G>(d, hn::Load(d, tail_ll), widen(tail_cls), vshift, first, acc);
  }
  for (size_t j = 0; j < G; ++j) sums[first + j] = hn::GetLane(hn::SumOfLanes(d, acc[j]));
}

void ClassExpSumsImpl(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n,
                      double shift, size_t num_classes, double* HWY_RESTRICT sums) {
  for (size_t first = 0; first < num_classes; first += kGroup) {
    const auto f = static_cast<uint16_t>(first);
    switch (std::min(kGroup, num_classes - first)) {
      case 1: ClassGroupSums<1>(log_lik, cls, n, shift, f, sums); break;
      case 2: ClassGroupSums<2>(log_lik, cls, n, shift, f, sums); break;
      case 3: ClassGroupSums<3>(log_lik, cls, n, shift, f, sums); break;
      case 4: ClassGroupSums<4>(log_lik, cls, n, shift, f, sums); break;
      case 5: ClassGroupSums<5>(log_lik, cls, n, shift, f, sums); break;
      case 6: ClassGroupSums<6>(log_lik, cls, n, shift, f, sums); break;
      case 7: ClassGroupSums<7>(log_lik, cls, n, shift, f, sums); break;
      default: ClassGroupSums<8>(log_lik, cls, n, shift, f, sums); break;
    }
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(MaxOfDoublesImpl);
HWY_EXPORT(ClassExpSumsImpl);

double MaxOfDoubles(const double* x, size_t n) { return HWY_DYNAMIC_DISPATCH(MaxOfDoublesImpl)(x, n); }

double MaxOfDoublesRef(const double* x, size_t n) {
  double result = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) result = std::max(result, x[i]);
  return result;
}

void ClassExpSums(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                  double* sums) {
  HWY_DYNAMIC_DISPATCH(ClassExpSumsImpl)(log_lik, cls, n, shift, num_classes, sums);
}

void ClassExpSumsRef(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                     double* sums) {
  std::fill(sums, sums + num_classes, 0.0);
  for (size_t i = 0; i < n; ++i) sums[cls[i]] += std::exp(log_lik[i] - shift);
}
}  // namespace ul::kernels
#endif

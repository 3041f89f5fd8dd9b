// kernels/class_posterior.cc
// Highway kernels of the class posterior's sums (SPEC section 3, eqs. 1 and 4): the maximum
// log-likelihood and per-class sums of exp(log-likelihood - shift), lanes = exemplars (dense, or
// listed with their classes gathered by id).
#include "kernels/class_posterior.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/status.h"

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

// One vector of exemplar lanes: log-likelihoods, classes (64-bit integers widened from the dense
// form's ids, doubles gathered from the listed forms' table, -1 in their padding lanes) and,
// for the listed sparse form, the exemplars' baseline weights.
template <class VC>
struct Lanes {
  hn::Vec<DF> log_lik;
  VC cls;
  hn::Vec<DF> weight;
};

// Entries i .. n - 1 (fewer than a vector's lanes) of log_lik and key into one vector's buffers,
// the lanes past n at -infinity (exp(-inf) = 0) with `pad_key`.
template <class Key>
HWY_INLINE void CopyTail(DF d, const double* log_lik, const Key* key, size_t i, size_t n, Key pad_key,
                         double* tail_log_lik, Key* tail_key) {
  for (size_t t = 0; t < hn::Lanes(d); ++t) {
    tail_log_lik[t] = i + t < n ? log_lik[i + t] : -std::numeric_limits<double>::infinity();
    tail_key[t] = i + t < n ? key[i + t] : pad_key;
  }
}

// The dense form's lanes i .. i + N - 1: log_lik[i], class cls[i] (16-bit ids).
class DenseLanes {
 public:
  static constexpr bool kWeights = false;
  DenseLanes(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls) : log_lik_(log_lik), cls_(cls) {}
  using ClassVec = hn::Vec<hn::Rebind<int64_t, DF>>;
  Lanes<ClassVec> Load(DF d, size_t i) const { return Widen(d, hn::LoadU(d, log_lik_ + i), cls_ + i); }
  // Lanes i .. n - 1, and padding at -infinity of class 0 (no weights: it adds exp(-inf) = 0).
  Lanes<ClassVec> LoadTail(DF d, size_t i, size_t n) const {
    HWY_ALIGN double ll[hn::MaxLanes(d)];
    HWY_ALIGN uint16_t cls[hn::MaxLanes(d)];
    CopyTail<uint16_t>(d, log_lik_, cls_, i, n, 0, ll, cls);
    return Widen(d, hn::Load(d, ll), cls);
  }

 private:
  static Lanes<ClassVec> Widen(DF d, hn::Vec<DF> log_lik, const uint16_t* cls) {
    const hn::Rebind<int64_t, DF> di;
    const hn::Rebind<int32_t, DF> di32;
    const hn::Rebind<uint16_t, DF> du16;
    return {log_lik, hn::PromoteTo(di, hn::PromoteTo(di32, hn::LoadU(du16, cls))), hn::Zero(d)};
  }
  const double* log_lik_;
  const uint16_t* cls_;
};

// A listed form's lanes j .. j + N - 1: log_lik[j] of exemplar ids[j], whose class (and with
// kWithWeights its weight) are gathered from the interleaved table (ExemplarWeightClassTable).
template <bool kWithWeights>
class ListedLanes {
 public:
  static constexpr bool kWeights = kWithWeights;
  ListedLanes(const double* HWY_RESTRICT log_lik, const uint32_t* HWY_RESTRICT ids, const double* HWY_RESTRICT table,
              uint32_t pad_id)
      : log_lik_(log_lik), ids_(ids), table_(table), pad_id_(pad_id) {}
  using ClassVec = hn::Vec<DF>;
  Lanes<ClassVec> Load(DF d, size_t j) const { return Gather(d, hn::LoadU(d, log_lik_ + j), ids_ + j); }
  // Lanes j .. n - 1 and padding at -infinity naming the table's padding entry (weight 0, class -1).
  Lanes<ClassVec> LoadTail(DF d, size_t j, size_t n) const {
    HWY_ALIGN double ll[hn::MaxLanes(d)];
    HWY_ALIGN uint32_t ids[hn::MaxLanes(d)];
    CopyTail(d, log_lik_, ids_, j, n, pad_id_, ll, ids);
    return Gather(d, hn::Load(d, ll), ids);
  }

 private:
  Lanes<ClassVec> Gather(DF d, hn::Vec<DF> log_lik, const uint32_t* ids) const {
    const hn::Rebind<int64_t, DF> di;
    const hn::Rebind<uint32_t, DF> du32;
    // Ids < 2^32 widen to non-negative 64-bit indices; entry i starts at table_[2i].
    const auto id = hn::BitCast(di, hn::PromoteTo(hn::Rebind<uint64_t, DF>(), hn::LoadU(du32, ids)));
    const auto at = hn::Add(id, id);
    const auto cls = hn::GatherIndex(d, table_ + 1, at);
    return {log_lik, cls, kWithWeights ? hn::GatherIndex(d, table_, at) : hn::Zero(d)};
  }
  const double* log_lik_;
  const uint32_t* ids_;
  const double* table_;
  uint32_t pad_id_;
};

// Adds exp(log_lik - shift), less weight_scale times the lane's weight where Source::kWeights, of
// one vector to the accumulators of classes first .. first + G - 1.
template <size_t G, bool kWeights, class VC>
HWY_INLINE void AddToClasses(DF d, const Lanes<VC>& lanes, hn::Vec<DF> shift, hn::Vec<DF> weight_scale,
                             uint16_t first, hn::Vec<DF>* acc) {
  const hn::DFromV<VC> dc;
  using TC = hn::TFromD<decltype(dc)>;
  auto term = hn::Exp(d, hn::Sub(lanes.log_lik, shift));
  if constexpr (kWeights) term = hn::NegMulAdd(weight_scale, lanes.weight, term);  // one rounding
  for (size_t j = 0; j < G; ++j) {
    const auto in_class = hn::RebindMask(d, hn::Eq(lanes.cls, hn::Set(dc, static_cast<TC>(first + j))));
    acc[j] = hn::IfThenElse(in_class, hn::Add(acc[j], term), acc[j]);  // one masked add on AVX-512
  }
}

// One pass over the n lanes of `source` for G <= kGroup classes starting at `first`.
template <size_t G, class Source>
void ClassGroupSums(const Source& source, size_t n, double shift, double weight_scale, uint16_t first,
                    double* HWY_RESTRICT sums) {
  const DF d;
  const size_t N = hn::Lanes(d);
  const auto vshift = hn::Set(d, shift), vscale = hn::Set(d, weight_scale);
  hn::Vec<DF> acc[G];
  for (size_t j = 0; j < G; ++j) acc[j] = hn::Zero(d);
  constexpr bool kWeights = Source::kWeights;
  size_t i = 0;
  for (; i + N <= n; i += N) AddToClasses<G, kWeights>(d, source.Load(d, i), vshift, vscale, first, acc);
  if (i < n) AddToClasses<G, kWeights>(d, source.LoadTail(d, i, n), vshift, vscale, first, acc);
  for (size_t j = 0; j < G; ++j) sums[first + j] = hn::GetLane(hn::SumOfLanes(d, acc[j]));
}

template <class Source>
void ClassSums(const Source& source, size_t n, double shift, double weight_scale, size_t num_classes,
               double* HWY_RESTRICT sums) {
  for (size_t first = 0; first < num_classes; first += kGroup) {
    const auto f = static_cast<uint16_t>(first);
    switch (std::min(kGroup, num_classes - first)) {
      case 1: ClassGroupSums<1>(source, n, shift, weight_scale, f, sums); break;
      case 2: ClassGroupSums<2>(source, n, shift, weight_scale, f, sums); break;
      case 3: ClassGroupSums<3>(source, n, shift, weight_scale, f, sums); break;
      case 4: ClassGroupSums<4>(source, n, shift, weight_scale, f, sums); break;
      case 5: ClassGroupSums<5>(source, n, shift, weight_scale, f, sums); break;
      case 6: ClassGroupSums<6>(source, n, shift, weight_scale, f, sums); break;
      case 7: ClassGroupSums<7>(source, n, shift, weight_scale, f, sums); break;
      default: ClassGroupSums<8>(source, n, shift, weight_scale, f, sums); break;
    }
  }
}

void ClassExpSumsImpl(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n,
                      double shift, size_t num_classes, double* HWY_RESTRICT sums) {
  ClassSums(DenseLanes(log_lik, cls), n, shift, 0.0, num_classes, sums);
}

void ListedClassExpSumsImpl(const double* HWY_RESTRICT log_lik, const uint32_t* HWY_RESTRICT ids, size_t n,
                            const double* HWY_RESTRICT table, uint32_t pad_id, double shift, double weight_scale,
                            size_t num_classes, double* HWY_RESTRICT sums) {
  if (weight_scale != 0.0) {
    ClassSums(ListedLanes<true>(log_lik, ids, table, pad_id), n, shift, weight_scale, num_classes, sums);
  } else {  // no weight term: no weight gathers
    ClassSums(ListedLanes<false>(log_lik, ids, table, pad_id), n, shift, 0.0, num_classes, sums);
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(MaxOfDoublesImpl);
HWY_EXPORT(ClassExpSumsImpl);
HWY_EXPORT(ListedClassExpSumsImpl);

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

std::vector<double> ExemplarWeightClassTable(std::span<const uint16_t> cls, std::span<const double> weight) {
  UL_CHECK(weight.empty() || weight.size() == cls.size());
  std::vector<double> table(2 * (cls.size() + 1));
  for (size_t i = 0; i < cls.size(); ++i) {
    table[2 * i] = weight.empty() ? 0.0 : weight[i];
    table[2 * i + 1] = cls[i];
  }
  table[2 * cls.size()] = 0.0;
  table[2 * cls.size() + 1] = -1.0;
  return table;
}

void ListedClassExpSums(const double* log_lik, const uint32_t* ids, size_t n, std::span<const double> table,
                        double shift, double weight_scale, size_t num_classes, double* sums) {
  UL_CHECK(table.size() >= 2 && table.size() % 2 == 0);
  const auto pad_id = static_cast<uint32_t>(table.size() / 2 - 1);
  HWY_DYNAMIC_DISPATCH(ListedClassExpSumsImpl)(log_lik, ids, n, table.data(), pad_id, shift, weight_scale,
                                               num_classes, sums);
}

void ListedClassExpSumsRef(const double* log_lik, const uint32_t* ids, size_t n, std::span<const double> table,
                           double shift, double weight_scale, size_t num_classes, double* sums) {
  std::fill(sums, sums + num_classes, 0.0);
  for (size_t j = 0; j < n; ++j) {
    const size_t at = 2 * size_t{ids[j]};
    sums[static_cast<size_t>(table[at + 1])] += std::exp(log_lik[j] - shift) - weight_scale * table[at];
  }
}
}  // namespace ul::kernels
#endif

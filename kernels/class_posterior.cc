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
  // Four independent maxima: one chain would wait out Max's latency (4 cycles) every vector.
  auto peak0 = hn::Set(d, kNegInf), peak1 = peak0, peak2 = peak0, peak3 = peak0;
  size_t i = 0;
  for (; i + 4 * N <= n; i += 4 * N) {
    peak0 = hn::Max(peak0, hn::LoadU(d, x + i));
    peak1 = hn::Max(peak1, hn::LoadU(d, x + i + N));
    peak2 = hn::Max(peak2, hn::LoadU(d, x + i + 2 * N));
    peak3 = hn::Max(peak3, hn::LoadU(d, x + i + 3 * N));
  }
  for (; i + N <= n; i += N) peak0 = hn::Max(peak0, hn::LoadU(d, x + i));
  const auto peak = hn::Max(hn::Max(peak0, peak1), hn::Max(peak2, peak3));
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

// Whether each lane of `lanes` is of class k.
template <class VC>
HWY_INLINE hn::Mask<DF> InClass(DF d, const Lanes<VC>& lanes, size_t k) {
  const hn::DFromV<VC> dc;
  return hn::RebindMask(d, hn::Eq(lanes.cls, hn::Set(dc, static_cast<hn::TFromD<decltype(dc)>>(k))));
}

// What a sums pass tracks beside the sums: nothing, the largest value of all lanes (one max per
// vector), or each class's largest (one masked max per class and vector).
enum class Track { kNothing, kMax, kClassPeaks };

// Adds exp(log_lik - shift), less weight_scale times the lane's weight where kWeights, of one
// vector to the accumulators of classes first .. first + G - 1, and tracks kTrack's maxima in
// peak[] (kMax: peak[0]). shift[j]: class first + j's shift with kPerClassShift (each lane takes
// its class's; lanes of other classes add to no accumulator), else shift[0] for every lane.
template <size_t G, bool kWeights, bool kPerClassShift, Track kTrack, class VC>
HWY_INLINE void AddToClasses(DF d, const Lanes<VC>& lanes, const hn::Vec<DF>* shift, hn::Vec<DF> weight_scale,
                             size_t first, hn::Vec<DF>* acc, hn::Vec<DF>* peak) {
  auto lane_shift = shift[0];
  if constexpr (kPerClassShift) {
    for (size_t j = 1; j < G; ++j) lane_shift = hn::IfThenElse(InClass(d, lanes, first + j), shift[j], lane_shift);
  }
  auto term = hn::Exp(d, hn::Sub(lanes.log_lik, lane_shift));
  if constexpr (kWeights) term = hn::NegMulAdd(weight_scale, lanes.weight, term);  // one rounding
  if constexpr (kTrack == Track::kMax) peak[0] = hn::Max(peak[0], lanes.log_lik);
  for (size_t j = 0; j < G; ++j) {
    const auto in_class = InClass(d, lanes, first + j);
    acc[j] = hn::IfThenElse(in_class, hn::Add(acc[j], term), acc[j]);  // one masked add on AVX-512
    if constexpr (kTrack == Track::kClassPeaks) {
      peak[j] = hn::IfThenElse(in_class, hn::Max(peak[j], lanes.log_lik), peak[j]);
    }
  }
}

// One pass over the n lanes of `source` for G <= kGroup classes starting at `first`: shifts
// as AddToClasses' (shifts[first + j] with kPerClassShift, else shifts[0]); kTrack's maxima
// (-infinity: no lane) to peaks[first + j] (kClassPeaks) or peaks[0] (kMax, every group's the same).
template <size_t G, bool kPerClassShift, Track kTrack, class Source>
void ClassGroupSums(const Source& source, size_t n, const double* HWY_RESTRICT shifts, double weight_scale,
                    size_t first, double* HWY_RESTRICT sums, double* HWY_RESTRICT peaks) {
  const DF d;
  const size_t N = hn::Lanes(d);
  hn::Vec<DF> vshift[G];
  for (size_t j = 0; j < G; ++j) vshift[j] = hn::Set(d, shifts[kPerClassShift ? first + j : 0]);
  const auto vscale = hn::Set(d, weight_scale);
  hn::Vec<DF> acc[G], peak[G];
  for (size_t j = 0; j < G; ++j) {
    acc[j] = hn::Zero(d);
    peak[j] = hn::Set(d, -std::numeric_limits<double>::infinity());
  }
  const auto add = [&](const auto& lanes) {
    AddToClasses<G, Source::kWeights, kPerClassShift, kTrack>(d, lanes, vshift, vscale, first, acc, peak);
  };
  size_t i = 0;
  for (; i + N <= n; i += N) add(source.Load(d, i));
  if (i < n) add(source.LoadTail(d, i, n));
  for (size_t j = 0; j < G; ++j) {
    sums[first + j] = hn::GetLane(hn::SumOfLanes(d, acc[j]));
    if constexpr (kTrack == Track::kClassPeaks) peaks[first + j] = hn::GetLane(hn::MaxOfLanes(d, peak[j]));
  }
  if constexpr (kTrack == Track::kMax) peaks[0] = hn::GetLane(hn::MaxOfLanes(d, peak[0]));
}

// peaks[first + j] = the largest log_lik of class first + j's lanes (-infinity: none), j < G,
// in one pass of a compare and a masked max per class and vector (padding lanes at -infinity).
template <size_t G, class Source>
void ClassGroupPeaks(const Source& source, size_t n, size_t first, double* HWY_RESTRICT peaks) {
  const DF d;
  const size_t N = hn::Lanes(d);
  hn::Vec<DF> peak[G];
  for (size_t j = 0; j < G; ++j) peak[j] = hn::Set(d, -std::numeric_limits<double>::infinity());
  const auto add = [&](const auto& lanes) {
    for (size_t j = 0; j < G; ++j) {
      peak[j] = hn::IfThenElse(InClass(d, lanes, first + j), hn::Max(peak[j], lanes.log_lik), peak[j]);
    }
  };
  size_t i = 0;
  for (; i + N <= n; i += N) add(source.Load(d, i));
  if (i < n) add(source.LoadTail(d, i, n));
  for (size_t j = 0; j < G; ++j) peaks[first + j] = hn::GetLane(hn::MaxOfLanes(d, peak[j]));
}

// Calls group.template operator()<G>(first) for each group of G <= kGroup classes.
template <class Group>
void ForClassGroups(size_t num_classes, const Group& group) {
  for (size_t first = 0; first < num_classes; first += kGroup) {
    switch (std::min(kGroup, num_classes - first)) {
      case 1: group.template operator()<1>(first); break;
      case 2: group.template operator()<2>(first); break;
      case 3: group.template operator()<3>(first); break;
      case 4: group.template operator()<4>(first); break;
      case 5: group.template operator()<5>(first); break;
      case 6: group.template operator()<6>(first); break;
      case 7: group.template operator()<7>(first); break;
      default: group.template operator()<8>(first); break;
    }
  }
}

template <bool kPerClassShift, Track kTrack = Track::kNothing, class Source>
void ClassSums(const Source& source, size_t n, const double* HWY_RESTRICT shifts, double weight_scale,
               size_t num_classes, double* HWY_RESTRICT sums, double* HWY_RESTRICT peaks = nullptr) {
  ForClassGroups(num_classes, [&]<size_t G>(size_t first) {
    ClassGroupSums<G, kPerClassShift, kTrack>(source, n, shifts, weight_scale, first, sums, peaks);
  });
}

template <class Source>
void ClassPeaks(const Source& source, size_t n, size_t num_classes, double* HWY_RESTRICT peaks) {
  ForClassGroups(num_classes, [&]<size_t G>(size_t first) { ClassGroupPeaks<G>(source, n, first, peaks); });
}

double ClassExpSumsImpl(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n,
                        double shift, size_t num_classes, double* HWY_RESTRICT sums) {
  if (num_classes == 0) return MaxOfDoublesImpl(log_lik, n);
  double max = -std::numeric_limits<double>::infinity();
  ClassSums<false, Track::kMax>(DenseLanes(log_lik, cls), n, &shift, 0.0, num_classes, sums, &max);
  return max;
}

void ClassExpSumsAboutShiftsImpl(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n,
                                 const double* HWY_RESTRICT shifts, size_t num_classes, double* HWY_RESTRICT sums) {
  ClassSums<true>(DenseLanes(log_lik, cls), n, shifts, 0.0, num_classes, sums);
}

void ClassPeaksImpl(const double* HWY_RESTRICT log_lik, const uint16_t* HWY_RESTRICT cls, size_t n,
                    size_t num_classes, double* HWY_RESTRICT peaks) {
  ClassPeaks(DenseLanes(log_lik, cls), n, num_classes, peaks);
}

void ListedClassExpSumsImpl(const double* HWY_RESTRICT log_lik, const uint32_t* HWY_RESTRICT ids, size_t n,
                            const double* HWY_RESTRICT table, uint32_t pad_id, double shift, double weight_scale,
                            size_t num_classes, double* HWY_RESTRICT sums, double* HWY_RESTRICT peaks) {
  const ListedLanes<true> weighted(log_lik, ids, table, pad_id);
  const ListedLanes<false> unweighted(log_lik, ids, table, pad_id);  // no weight term: no weight gathers
  if (weight_scale != 0.0) {
    if (peaks != nullptr) {
      ClassSums<false, Track::kClassPeaks>(weighted, n, &shift, weight_scale, num_classes, sums, peaks);
    } else {
      ClassSums<false>(weighted, n, &shift, weight_scale, num_classes, sums);
    }
  } else if (peaks != nullptr) {
    ClassSums<false, Track::kClassPeaks>(unweighted, n, &shift, 0.0, num_classes, sums, peaks);
  } else {
    ClassSums<false>(unweighted, n, &shift, 0.0, num_classes, sums);
  }
}

void ListedClassExpSumsAboutShiftsImpl(const double* HWY_RESTRICT log_lik, const uint32_t* HWY_RESTRICT ids,
                                       size_t n, const double* HWY_RESTRICT table, uint32_t pad_id,
                                       const double* HWY_RESTRICT shifts, size_t num_classes,
                                       double* HWY_RESTRICT sums) {
  ClassSums<true>(ListedLanes<false>(log_lik, ids, table, pad_id), n, shifts, 0.0, num_classes, sums);
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
namespace {

// The padding entry's id (the last) of an ExemplarWeightClassTable.
uint32_t TablePadId(std::span<const double> table) {
  UL_CHECK(table.size() >= 2 && table.size() % 2 == 0);
  return static_cast<uint32_t>(table.size() / 2 - 1);
}

}  // namespace

HWY_EXPORT(MaxOfDoublesImpl);
HWY_EXPORT(ClassExpSumsImpl);
HWY_EXPORT(ListedClassExpSumsImpl);
HWY_EXPORT(ClassExpSumsAboutShiftsImpl);
HWY_EXPORT(ClassPeaksImpl);
HWY_EXPORT(ListedClassExpSumsAboutShiftsImpl);

double MaxOfDoubles(const double* x, size_t n) { return HWY_DYNAMIC_DISPATCH(MaxOfDoublesImpl)(x, n); }

double MaxOfDoublesRef(const double* x, size_t n) {
  double result = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) result = std::max(result, x[i]);
  return result;
}

double ClassExpSums(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                    double* sums) {
  return HWY_DYNAMIC_DISPATCH(ClassExpSumsImpl)(log_lik, cls, n, shift, num_classes, sums);
}

double ClassExpSumsRef(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                       double* sums) {
  std::fill(sums, sums + num_classes, 0.0);
  for (size_t i = 0; i < n; ++i) sums[cls[i]] += std::exp(log_lik[i] - shift);
  return MaxOfDoublesRef(log_lik, n);
}

void ClassExpSumsAboutShifts(const double* log_lik, const uint16_t* cls, size_t n, const double* shifts,
                             size_t num_classes, double* sums) {
  HWY_DYNAMIC_DISPATCH(ClassExpSumsAboutShiftsImpl)(log_lik, cls, n, shifts, num_classes, sums);
}

void ClassExpSumsAboutShiftsRef(const double* log_lik, const uint16_t* cls, size_t n, const double* shifts,
                                size_t num_classes, double* sums) {
  std::fill(sums, sums + num_classes, 0.0);
  for (size_t i = 0; i < n; ++i) sums[cls[i]] += std::exp(log_lik[i] - shifts[cls[i]]);
}

void ClassPeaks(const double* log_lik, const uint16_t* cls, size_t n, size_t num_classes, double* peaks) {
  HWY_DYNAMIC_DISPATCH(ClassPeaksImpl)(log_lik, cls, n, num_classes, peaks);
}

void ClassPeaksRef(const double* log_lik, const uint16_t* cls, size_t n, size_t num_classes, double* peaks) {
  std::fill(peaks, peaks + num_classes, -std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < n; ++i) peaks[cls[i]] = std::max(peaks[cls[i]], log_lik[i]);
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
                        double shift, double weight_scale, size_t num_classes, double* sums, double* peaks) {
  const uint32_t pad_id = TablePadId(table);
  HWY_DYNAMIC_DISPATCH(ListedClassExpSumsImpl)(log_lik, ids, n, table.data(), pad_id, shift, weight_scale,
                                               num_classes, sums, peaks);
}

void ListedClassExpSumsAboutShifts(const double* log_lik, const uint32_t* ids, size_t n,
                                   std::span<const double> table, const double* shifts, size_t num_classes,
                                   double* sums) {
  const uint32_t pad_id = TablePadId(table);
  HWY_DYNAMIC_DISPATCH(ListedClassExpSumsAboutShiftsImpl)(log_lik, ids, n, table.data(), pad_id, shifts, num_classes,
                                                          sums);
}

void ListedClassExpSumsAboutShiftsRef(const double* log_lik, const uint32_t* ids, size_t n,
                                      std::span<const double> table, const double* shifts, size_t num_classes,
                                      double* sums) {
  std::fill(sums, sums + num_classes, 0.0);
  for (size_t j = 0; j < n; ++j) {
    const auto k = static_cast<size_t>(table[2 * size_t{ids[j]} + 1]);
    sums[k] += std::exp(log_lik[j] - shifts[k]);
  }
}

void ListedClassExpSumsRef(const double* log_lik, const uint32_t* ids, size_t n, std::span<const double> table,
                           double shift, double weight_scale, size_t num_classes, double* sums, double* peaks) {
  std::fill(sums, sums + num_classes, 0.0);
  if (peaks != nullptr) std::fill(peaks, peaks + num_classes, -std::numeric_limits<double>::infinity());
  for (size_t j = 0; j < n; ++j) {
    const size_t at = 2 * size_t{ids[j]};
    const auto k = static_cast<size_t>(table[at + 1]);
    sums[k] += std::exp(log_lik[j] - shift) - weight_scale * table[at];
    if (peaks != nullptr) peaks[k] = std::max(peaks[k], log_lik[j]);
  }
}
}  // namespace ul::kernels
#endif

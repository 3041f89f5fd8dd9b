// kernels/class_log_sums.cc
// Per-class log-sums of exemplar likelihoods from dense, survivor and sparse kernel outputs
// (SPEC section 3, eq. 4).
#include "kernels/class_log_sums.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "engine/status.h"
#include "kernels/class_posterior.h"

namespace ul::kernels {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();
// Below this a class sum may hold exps that lost precision (subnormal or flushed, < 2.3e-308
// each, so < E * 2.3e-308 in all): 1e-200 keeps that under 1e-100 relative.
constexpr double kTrustedSum = 1e-200;
// A class's sum is taken as T_k + (L_k - a W_k) only while it keeps this share of T_k (the
// cancellation bound in class_log_sums.h).
constexpr double kTrustedShare = 1.0 / 512.0;

// ln sum over the values v that for_each(f) passes to f of exp(v) - shift, about their own
// maximum (the reference's way), for a sparse class whose sum about the overall maximum is too
// small to trust. Rare: every exemplar of the class trails the maximum by > ~460 nats.
template <class ForEach>
double OwnPeakLogSum(double shift, ForEach for_each) {
  double peak = kNegInf;
  for_each([&](double v) { peak = std::max(peak, v); });
  if (peak == kNegInf) return kNegInf;
  double sum = 0.0;
  for_each([&](double v) { sum += std::exp(v - peak); });
  return (peak - shift) + std::log(sum);
}

// Every class's log-sum about its own peak, less `shift`, from SIMD passes over an output made
// on the first call: `peaks_of(peaks)` (the classes' largest values, ClassPeaks), then, only if
// some class with a value needs it, `sums_about(shifts, sums)` (each class's sum of exps about its
// own shift, ClassExpSumsAboutShifts). LogsOfSums' fallback for the dense and survivor forms; a
// class whose sum is too small to trust most often has no value at all (a class the bail-out
// discarded whole), which the peaks alone tell. Each class sum about its own peak is >= 1 (its
// peak adds exp(0) = 1), so no exp that counts is flushed. Scratch: per thread, 3K doubles.
template <class PeaksOf, class SumsAbout>
class OwnPeakLogSums {
 public:
  OwnPeakLogSums(size_t num_classes, double shift, PeaksOf peaks_of, SumsAbout sums_about)
      : num_classes_(num_classes), shift_(shift), peaks_of_(peaks_of), sums_about_(sums_about) {}
  double operator()(size_t k) {
    thread_local std::vector<double> scratch;
    const size_t K = num_classes_;
    if (peak_ == nullptr) {
      if (scratch.size() < 3 * K) scratch.resize(3 * K);
      peak_ = scratch.data();
      peaks_of_(peak_);
    }
    if (peak_[k] == kNegInf) return kNegInf;
    if (sum_ == nullptr) {
      double* own_shift = scratch.data() + K;
      sum_ = scratch.data() + 2 * K;
      for (size_t c = 0; c < K; ++c) own_shift[c] = peak_[c] == kNegInf ? 0.0 : peak_[c];
      sums_about_(own_shift, sum_);
    }
    return (peak_[k] - shift_) + std::log(sum_[k]);
  }

 private:
  size_t num_classes_;
  double shift_;
  PeaksOf peaks_of_;
  SumsAbout sums_about_;
  double* peak_ = nullptr;  // in the thread's scratch once made
  double* sum_ = nullptr;
};

// Replaces per-class sums of exps with their logarithms; a class without members
// (class_members[k] == 0; class_members empty: not known) gets -infinity, and those too small to
// trust (< kTrustedSum, 0 included) own_peak(k). (Highway's vector Log over the K classes was
// tried: slower than K libm calls for K = 5-7.)
template <class OwnPeak>
void LogsOfSums(std::span<double> sums, std::span<const uint32_t> class_members, OwnPeak&& own_peak) {
  for (size_t k = 0; k < sums.size(); ++k) {
    if (sums[k] >= kTrustedSum) {
      sums[k] = std::log(sums[k]);
    } else {
      sums[k] = !class_members.empty() && class_members[k] == 0 ? kNegInf : own_peak(k);
    }
  }
}

// The shift of the dense and survivor forms' sums in one pass over the values instead of two
// (a maximum pass, then the exps): the largest of the first kShiftSample values, a lower bound of
// the maximum, which the sums pass finds as well (sums_about(shift) returns it). The shift holds
// if it is at most kShiftSlack below the maximum: every exp is then <= e^300 (no overflow: the
// sums stay < E e^300, and the linear posterior's scores < 1e200), and the precision is that
// about the maximum (each exp within 1 ulp wherever it is normal; a class is trusted when its
// sum about the shift is >= 1e-200, whatever the shift). Otherwise (a sample far below the best,
// or all -infinity) the pass runs again about the maximum. Returns the shift, -infinity when
// every value is -infinity (sums unset).
constexpr size_t kShiftSample = 16;
constexpr double kShiftSlack = 300.0;

template <class SumsAbout>
double SumsAboutSampledShift(const double* values, size_t n, SumsAbout sums_about) {
  double shift = MaxOfDoublesRef(values, std::min(n, kShiftSample));
  if (shift != kNegInf) {
    const double max = sums_about(shift);
    if (max - shift <= kShiftSlack) return shift;
    shift = max;
  } else {
    shift = MaxOfDoubles(values, n);
    if (shift == kNegInf) return kNegInf;
  }
  sums_about(shift);
  return shift;
}

// The dense form's sums of exps about the returned shift (SumsAboutSampledShift).
double DenseSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class, std::span<double> sums) {
  return SumsAboutSampledShift(log_lik.data(), log_lik.size(), [&](double shift) {
    return ClassExpSums(log_lik.data(), exemplar_class.data(), log_lik.size(), shift, sums.size(), sums.data());
  });
}

// DenseSums' sums about `shift` to log-sums (LogsOfSums, own peaks by SIMD passes over E).
void DenseLogsOfSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                     std::span<const uint32_t> class_members, double shift, std::span<double> sums) {
  const double* value = log_lik.data();
  const uint16_t* cls = exemplar_class.data();
  const size_t E = log_lik.size(), K = sums.size();
  LogsOfSums(sums, class_members,
             OwnPeakLogSums(
                 K, shift, [&](double* peaks) { ClassPeaks(value, cls, E, K, peaks); },
                 [&](const double* shifts, double* own) { ClassExpSumsAboutShifts(value, cls, E, shifts, K, own); }));
}

// Fills slot[ids[j]] = j for the listed exemplars (slot: E entries, all -1 before) and clears
// them again when it goes out of scope.
class ListedSlots {
 public:
  ListedSlots(std::vector<int32_t>& slot, std::span<const uint32_t> ids) : slot_(slot), ids_(ids) {
    for (size_t j = 0; j < ids.size(); ++j) slot_[ids[j]] = static_cast<int32_t>(j);
  }
  ~ListedSlots() {
    for (uint32_t id : ids_) slot_[id] = -1;
  }
  int32_t operator[](uint32_t exemplar) const { return slot_[exemplar]; }

 private:
  std::vector<int32_t>& slot_;
  std::span<const uint32_t> ids_;
};

}  // namespace

double DenseClassLogSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                         std::span<double> log_sums, std::span<const uint32_t> class_members) {
  UL_CHECK(class_members.empty() || class_members.size() == log_sums.size());
  const double shift = DenseSums(log_lik, exemplar_class, log_sums);
  if (shift == kNegInf) {
    std::fill(log_sums.begin(), log_sums.end(), kNegInf);
    return 0.0;
  }
  DenseLogsOfSums(log_lik, exemplar_class, class_members, shift, log_sums);
  return shift;
}

ClassLogSums::ClassLogSums(std::span<const uint16_t> exemplar_class, size_t num_classes,
                           std::span<const double> sparse_baseline)
    : class_(exemplar_class), num_classes_(num_classes), baseline_(sparse_baseline), class_size_(num_classes, 0) {
  for (uint16_t k : class_) {
    UL_CHECK(k < num_classes_);
    ++class_size_[k];
  }
  if (baseline_.empty()) {
    table_ = ExemplarWeightClassTable(class_, {});
    return;
  }
  UL_CHECK(baseline_.size() == class_.size());
  const size_t E = class_.size();
  member_begin_.assign(num_classes_ + 1, 0);
  top_peak_ = kNegInf;
  for (size_t i = 0; i < E; ++i) {
    top_peak_ = std::max(top_peak_, baseline_[i]);
    ++member_begin_[class_[i] + 1];
  }
  for (size_t k = 0; k < num_classes_; ++k) member_begin_[k + 1] += member_begin_[k];
  members_.resize(E);
  std::vector<uint32_t> fill(member_begin_.begin(), member_begin_.end() - 1);
  std::vector<double> weight(E);
  std::vector<long double> mass(num_classes_, 0.0L);  // V_k to ~1e-19: the cancellation's reference
  for (size_t i = 0; i < E; ++i) {
    const uint16_t k = class_[i];
    members_[fill[k]++] = static_cast<uint32_t>(i);
    weight[i] = std::exp(baseline_[i] - top_peak_);
    mass[k] += weight[i];
  }
  mass_.assign(mass.begin(), mass.end());
  table_ = ExemplarWeightClassTable(class_, weight);
}

double ClassLogSums::Compute(const LikelihoodOutput& out, std::span<double> log_sums) const {
  UL_CHECK(log_sums.size() == num_classes_);
  const std::span<double> peaks = Peaks();
  const double shift = Sums(out, log_sums, peaks);
  if (shift == kNegInf) {
    std::fill(log_sums.begin(), log_sums.end(), kNegInf);
    return 0.0;
  }
  SumsToLogSums(out, shift, peaks, log_sums);
  return shift;
}

double ClassLogSums::Sums(const LikelihoodOutput& out, std::span<double> sums, std::span<double> peaks) const {
  UL_CHECK(sums.size() == num_classes_ && out.num_exemplars == class_.size());
  if (out.form == LikelihoodOutput::Form::kDense) return DenseSums(out.log_lik, class_, sums);
  UL_CHECK(out.log_lik.size() == out.exemplars.size());
  if (out.form == LikelihoodOutput::Form::kSparse) {
    UL_CHECK(out.baseline.data() == baseline_.data());
    return SparseSums(out, sums);
  }
  // kSurvivors: the listed exemplars are all there is; their peaks come with the sums.
  const size_t n = out.exemplars.size();
  return SumsAboutSampledShift(out.log_lik.data(), n, [&](double shift) {
    ListedClassExpSums(out.log_lik.data(), out.exemplars.data(), n, table_, shift, 0.0, num_classes_, sums.data(),
                       peaks.data());
    return num_classes_ == 0 ? MaxOfDoubles(out.log_lik.data(), n) : *std::max_element(peaks.begin(), peaks.end());
  });
}

void ClassLogSums::SumsToLogSums(const LikelihoodOutput& out, double shift, std::span<const double> peaks,
                                 std::span<double> sums) const {
  if (out.form == LikelihoodOutput::Form::kDense) {
    DenseLogsOfSums(out.log_lik, class_, class_size_, shift, sums);
  } else if (out.form == LikelihoodOutput::Form::kSparse) {
    LogsOfSums(sums, class_size_, [&](size_t k) { return SparseOwnPeakLogSum(out, k, shift); });
  } else {  // kSurvivors: the peaks are known; sums about them by a SIMD pass over the list
    const double* value = out.log_lik.data();
    const uint32_t* ids = out.exemplars.data();
    const size_t n = out.exemplars.size(), K = num_classes_;
    LogsOfSums(sums, class_size_,
               OwnPeakLogSums(
                   K, shift, [&](double* own_peaks) { std::copy(peaks.begin(), peaks.end(), own_peaks); },
                   [&](const double* shifts, double* own) {
                     ListedClassExpSumsAboutShifts(value, ids, n, table_, shifts, K, own);
                   }));
  }
}

std::span<double> ClassLogSums::Peaks() const {
  thread_local std::vector<double> peaks;
  if (peaks.size() < num_classes_) peaks.resize(num_classes_);
  return {peaks.data(), num_classes_};
}

std::vector<int32_t>& ClassLogSums::Slots() const {
  thread_local std::vector<int32_t> slot;
  if (slot.size() < class_.size()) slot.assign(class_.size(), -1);
  return slot;
}

double ClassLogSums::SparseSums(const LikelihoodOutput& out, std::span<double> sums) const {
  // The unlisted exemplars sit at baseline + offset <= top_peak_ + offset, and exemplar i's
  // weight u_i times `scale` (a) is e^(baseline_i + offset - shift).
  const size_t n = out.exemplars.size(), K = num_classes_;
  const double* value = out.log_lik.data();
  const double offset = out.offset;
  const double shift = std::max(MaxOfDoubles(value, n), offset + top_peak_);
  const double scale = std::exp(top_peak_ - (shift - offset));
  ListedClassExpSums(value, out.exemplars.data(), n, table_, shift, scale, K, sums.data());  // L_k - a W_k
  std::optional<ListedSlots> slots;  // filled only if some class needs its members directly
  for (size_t k = 0; k < K; ++k) {
    const double baseline_mass = scale * mass_[k];  // T_k
    double& total = sums[k];
    total += baseline_mass;
    if (total >= kTrustedShare * baseline_mass) continue;
    // The listed exemplars held most of the class's baseline mass and lost it: the subtraction
    // cancelled, so sum the class directly (unlisted members by weight, listed ones by exp).
    if (!slots) slots.emplace(Slots(), out.exemplars);
    double unlisted = 0.0, listed = 0.0;
    for (size_t m = member_begin_[k]; m < member_begin_[k + 1]; ++m) {
      const int32_t j = (*slots)[members_[m]];
      if (j < 0) {
        unlisted += table_[2 * size_t{members_[m]}];
      } else {
        listed += std::exp(value[j] - shift);
      }
    }
    total = scale * unlisted + listed;
  }
  return shift;
}

double ClassLogSums::SparseOwnPeakLogSum(const LikelihoodOutput& out, size_t k, double shift) const {
  if (member_begin_[k] == member_begin_[k + 1]) return kNegInf;  // no exemplars
  const ListedSlots slots(Slots(), out.exemplars);
  return OwnPeakLogSum(shift, [&](auto f) {  // every member, listed or not
    for (size_t m = member_begin_[k]; m < member_begin_[k + 1]; ++m) {
      const int32_t j = slots[members_[m]];
      f(j >= 0 ? out.log_lik[j] : baseline_[members_[m]] + out.offset);
    }
  });
}

void ClassLogSums::Posterior(const LikelihoodOutput& out, std::span<const double> priors,
                             std::span<const uint32_t> class_members, std::span<double> posterior) const {
  UL_CHECK(priors.size() == num_classes_ && class_members.size() == num_classes_);
  const std::span<double> peaks = Peaks();
  const double shift = Sums(out, posterior, peaks);
  if (shift == kNegInf) {  // every exemplar discarded: no class has a score
    std::fill(posterior.begin(), posterior.end(), 0.0);
    return;
  }
  // Linear when every class that counts has a trusted sum and a normal score: eq. (4)'s
  // prior_k s_k / n_k, normalised, with no logarithm or exp per class. A class the bail-out
  // discarded whole (kSurvivors, no value listed) counts for nothing, as in the reference.
  const bool survivors = out.form == LikelihoodOutput::Form::kSurvivors;
  const auto counts = [&](size_t k) {
    return class_members[k] != 0 && priors[k] > 0.0 && !(survivors && peaks[k] == kNegInf);
  };
  double total = 0.0;
  bool linear = true;
  for (size_t k = 0; k < num_classes_ && linear; ++k) {
    if (!counts(k)) continue;
    const double score = posterior[k] * (priors[k] / class_members[k]);
    linear = posterior[k] >= kTrustedSum && score >= kTrustedSum && score <= 1e200;
    total += score;
  }
  if (linear && total > 0.0) {
    for (size_t k = 0; k < num_classes_; ++k) {
      posterior[k] = counts(k) ? posterior[k] * (priors[k] / class_members[k]) / total : 0.0;
    }
    return;
  }
  SumsToLogSums(out, shift, peaks, posterior);
  PosteriorFromClassLogSums(priors, class_members, posterior);
}

void PosteriorFromClassLogSums(std::span<const double> priors, std::span<const uint32_t> class_members,
                               std::span<double> posterior) {
  double best = kNegInf;
  for (size_t k = 0; k < priors.size(); ++k) {
    double& score = posterior[k];  // the class log-sum, then its score
    if (class_members[k] == 0 || !(priors[k] > 0.0) || score == kNegInf) {
      score = kNegInf;
      continue;
    }
    score += std::log(priors[k] / class_members[k]);
    best = std::max(best, score);
  }
  if (best == kNegInf) {
    std::fill(posterior.begin(), posterior.end(), 0.0);
    return;
  }
  double total = 0.0;
  for (double& p : posterior) total += p = p == kNegInf ? 0.0 : std::exp(p - best);
  for (double& p : posterior) p /= total;
}

}  // namespace ul::kernels

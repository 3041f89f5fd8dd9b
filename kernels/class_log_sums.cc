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
// maximum (the reference's way), for a class whose sum about the overall maximum is too small
// to trust. Rare: every exemplar of the class trails the maximum by > ~460 nats.
template <class ForEach>
double OwnPeakLogSum(double shift, ForEach for_each) {
  double peak = kNegInf;
  for_each([&](double v) { peak = std::max(peak, v); });
  if (peak == kNegInf) return kNegInf;
  double sum = 0.0;
  for_each([&](double v) { sum += std::exp(v - peak); });
  return (peak - shift) + std::log(sum);
}

// OwnPeakLogSum over the entries i < n of class k (class_of(i) == k).
template <class ClassOf, class Value>
double OwnPeakLogSum(size_t n, ClassOf class_of, size_t k, double shift, Value value) {
  return OwnPeakLogSum(shift, [&](auto f) {
    for (size_t i = 0; i < n; ++i) {
      if (class_of(i) == k) f(value(i));
    }
  });
}

// Replaces per-class sums of exps with their logarithms, and those too small to trust
// (< kTrustedSum, 0 included) with own_peak(k). (Highway's vector Log over the K classes was
// tried: slower than K libm calls for K = 5-7.)
template <class OwnPeak>
void LogsOfSums(std::span<double> sums, OwnPeak own_peak) {
  for (size_t k = 0; k < sums.size(); ++k) sums[k] = sums[k] >= kTrustedSum ? std::log(sums[k]) : own_peak(k);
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
                         std::span<double> log_sums) {
  const double shift = MaxOfDoubles(log_lik.data(), log_lik.size());
  if (shift == kNegInf) {
    std::fill(log_sums.begin(), log_sums.end(), kNegInf);
    return 0.0;
  }
  ClassExpSums(log_lik.data(), exemplar_class.data(), log_lik.size(), shift, log_sums.size(), log_sums.data());
  LogsOfSums(log_sums, [&](size_t k) {
    return OwnPeakLogSum(log_lik.size(), [&](size_t i) { return size_t{exemplar_class[i]}; }, k, shift,
                         [&](size_t i) { return log_lik[i]; });
  });
  return shift;
}

ClassLogSums::ClassLogSums(std::span<const uint16_t> exemplar_class, size_t num_classes,
                           std::span<const double> sparse_baseline)
    : class_(exemplar_class), num_classes_(num_classes), baseline_(sparse_baseline) {
  for (uint16_t k : class_) UL_CHECK(k < num_classes_);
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
  UL_CHECK(log_sums.size() == num_classes_ && out.num_exemplars == class_.size());
  if (out.form == LikelihoodOutput::Form::kDense) return DenseClassLogSums(out.log_lik, class_, log_sums);
  return ComputeListed(out, log_sums);
}

double ClassLogSums::ComputeListed(const LikelihoodOutput& out, std::span<double> log_sums) const {
  UL_CHECK(out.log_lik.size() == out.exemplars.size());
  if (out.form == LikelihoodOutput::Form::kSparse) {
    UL_CHECK(out.baseline.data() == baseline_.data());
    const double shift = SparseSums(out, log_sums);
    LogsOfSums(log_sums, [&](size_t k) { return SparseOwnPeakLogSum(out, k, shift); });
    return shift;
  }
  // kSurvivors: the listed exemplars are all there is.
  const size_t n = out.exemplars.size();
  const double* value = out.log_lik.data();
  const uint32_t* ids = out.exemplars.data();
  const double shift = MaxOfDoubles(value, n);
  if (shift == kNegInf) {
    std::fill(log_sums.begin(), log_sums.end(), kNegInf);
    return 0.0;
  }
  ListedClassExpSums(value, ids, n, table_, shift, 0.0, num_classes_, log_sums.data());
  LogsOfSums(log_sums, [&](size_t k) {
    return OwnPeakLogSum(n, [&](size_t j) { return size_t{class_[ids[j]]}; }, k, shift,
                         [&](size_t j) { return value[j]; });
  });
  return shift;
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
  if (out.form != LikelihoodOutput::Form::kSparse) {
    Compute(out, posterior);
    PosteriorFromClassLogSums(priors, class_members, posterior);
    return;
  }
  UL_CHECK(posterior.size() == num_classes_ && out.num_exemplars == class_.size());
  UL_CHECK(out.baseline.data() == baseline_.data() && out.log_lik.size() == out.exemplars.size());
  const double shift = SparseSums(out, posterior);
  // Linear when every class that counts has a trusted sum and a normal score: eq. (4)'s
  // prior_k s_k / n_k, normalised, with no logarithm or exp per class.
  const auto counts = [&](size_t k) { return class_members[k] != 0 && priors[k] > 0.0; };
  double total = 0.0;
  bool linear = true;
  for (size_t k = 0; k < num_classes_ && linear; ++k) {
    if (!counts(k)) continue;
    const double score = posterior[k] * (priors[k] / class_members[k]);
    linear = posterior[k] >= kTrustedSum && score >= kTrustedSum && score <= 1e200;
    total += score;
  }
  if (linear) {
    for (size_t k = 0; k < num_classes_; ++k) {
      posterior[k] = counts(k) ? posterior[k] * (priors[k] / class_members[k]) / total : 0.0;
    }
    return;
  }
  LogsOfSums(posterior, [&](size_t k) { return SparseOwnPeakLogSum(out, k, shift); });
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

// kernels/class_log_sums.cc
// Per-class log-sums of exemplar likelihoods from dense, survivor and sparse kernel outputs
// (SPEC section 3, eq. 4).
#include "kernels/class_log_sums.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/status.h"
#include "kernels/class_posterior.h"

namespace ul::kernels {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();
// Below this a class sum may hold exps that lost precision (subnormal or flushed, < 2.3e-308
// each, so < E * 2.3e-308 in all): 1e-200 keeps that under 1e-100 relative.
constexpr double kTrustedSum = 1e-200;
// The unlisted baseline mass is taken as S_k - W_k only while it keeps this share of S_k.
constexpr double kTrustedRemainder = 1.0 / 1024.0;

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

// OwnPeakLogSum over the entries i < n of class k.
template <class Value>
double OwnPeakLogSum(size_t n, const uint16_t* cls, uint16_t k, double shift, Value value) {
  return OwnPeakLogSum(shift, [&](auto f) {
    for (size_t i = 0; i < n; ++i) {
      if (cls[i] == k) f(value(i));
    }
  });
}

// From per-class sums of exp(v - shift): their logarithms, or the own-peak sum where too small.
template <class Value>
void LogsOfSums(size_t n, const uint16_t* cls, double shift, Value value, std::span<double> sums) {
  for (size_t k = 0; k < sums.size(); ++k) {
    sums[k] = sums[k] >= kTrustedSum ? std::log(sums[k])
                                     : OwnPeakLogSum(n, cls, static_cast<uint16_t>(k), shift, value);
  }
}

}  // namespace

double DenseClassLogSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                         std::span<double> log_sums) {
  const double shift = MaxOfDoubles(log_lik.data(), log_lik.size());
  if (shift == kNegInf) {
    std::fill(log_sums.begin(), log_sums.end(), kNegInf);
    return 0.0;
  }
  ClassExpSums(log_lik.data(), exemplar_class.data(), log_lik.size(), shift, log_sums.size(), log_sums.data());
  LogsOfSums(log_lik.size(), exemplar_class.data(), shift, [&](size_t i) { return log_lik[i]; }, log_sums);
  return shift;
}

ClassLogSums::ClassLogSums(std::span<const uint16_t> exemplar_class, size_t num_classes,
                           std::span<const double> sparse_baseline)
    : class_(exemplar_class), num_classes_(num_classes), baseline_(sparse_baseline) {
  if (baseline_.empty()) return;
  UL_CHECK(baseline_.size() == class_.size());
  const size_t E = class_.size();
  peak_.assign(num_classes_, kNegInf);
  member_begin_.assign(num_classes_ + 1, 0);
  for (size_t i = 0; i < E; ++i) {
    peak_[class_[i]] = std::max(peak_[class_[i]], baseline_[i]);
    ++member_begin_[class_[i] + 1];
  }
  for (size_t k = 0; k < num_classes_; ++k) member_begin_[k + 1] += member_begin_[k];
  members_.resize(E);
  std::vector<uint32_t> fill(member_begin_.begin(), member_begin_.end() - 1);
  weight_.resize(E);
  std::vector<long double> mass(num_classes_, 0.0L);  // S_k to ~1e-19: the subtraction's reference
  for (size_t i = 0; i < E; ++i) {
    const uint16_t k = class_[i];
    members_[fill[k]++] = static_cast<uint32_t>(i);
    weight_[i] = {std::exp(baseline_[i] - peak_[k]), k};
    mass[k] += weight_[i].weight;
  }
  mass_.assign(mass.begin(), mass.end());
}

double ClassLogSums::Compute(const LikelihoodOutput& out, std::span<double> log_sums) const {
  UL_CHECK(log_sums.size() == num_classes_ && out.num_exemplars == class_.size());
  if (out.form == LikelihoodOutput::Form::kDense) return DenseClassLogSums(out.log_lik, class_, log_sums);
  return ComputeListed(out, log_sums);
}

double ClassLogSums::ComputeListed(const LikelihoodOutput& out, std::span<double> log_sums) const {
  const bool sparse = out.form == LikelihoodOutput::Form::kSparse;
  UL_CHECK(!sparse || out.baseline.data() == baseline_.data());
  const size_t n = out.exemplars.size(), K = num_classes_;
  // The listed values relative to the offset, and their classes, contiguous for the SIMD exps.
  thread_local std::vector<double> value;
  thread_local std::vector<uint16_t> cls;
  value.resize(n);
  cls.resize(n);
  const double offset = sparse ? out.offset : 0.0;
  const uint32_t* ids = out.exemplars.data();
  // W_k in kChains interleaved sets of class accumulators: one set's add waits on its previous
  // store to the same class (~9 cycles, and consecutive listed exemplars often share a class),
  // so one set would make a chain of the whole list.
  constexpr size_t kChains = 4;
  thread_local std::vector<double> listed_mass;  // W_k: [chain * K + k]
  if (sparse) {
    listed_mass.assign(kChains * K, 0.0);
    for (size_t j = 0; j < n; ++j) {
      const ExemplarWeight& w = weight_[ids[j]];
      value[j] = out.log_lik[j] - offset;
      cls[j] = static_cast<uint16_t>(w.cls);
      listed_mass[(j % kChains) * K + w.cls] += w.weight;
    }
  } else {
    for (size_t j = 0; j < n; ++j) {
      value[j] = out.log_lik[j];
      cls[j] = class_[ids[j]];
    }
  }
  // Not folded into the loop above: a running max is a chain of n dependent maxsd.
  double shift = MaxOfDoubles(value.data(), n);
  if (!sparse) {  // kSurvivors: the listed exemplars are all there is
    if (shift == kNegInf) {
      std::fill(log_sums.begin(), log_sums.end(), kNegInf);
      return 0.0;
    }
    ClassExpSums(value.data(), cls.data(), n, shift, K, log_sums.data());
    LogsOfSums(n, cls.data(), shift, [&](size_t j) { return value[j]; }, log_sums);
    return shift;
  }
  for (size_t k = 0; k < K; ++k) shift = std::max(shift, peak_[k]);
  ClassExpSums(value.data(), cls.data(), n, shift, K, log_sums.data());  // L_k
  for (size_t c = 1; c < kChains; ++c) {
    for (size_t k = 0; k < K; ++k) listed_mass[k] += listed_mass[c * K + k];
  }
  // Each exemplar's listed slot, filled only if some class needs its unlisted members directly.
  thread_local std::vector<int32_t> slot;
  bool slots_filled = false;
  const auto fill_slots = [&] {
    if (slots_filled) return;
    if (slot.size() < class_.size()) slot.assign(class_.size(), -1);
    for (size_t j = 0; j < n; ++j) slot[out.exemplars[j]] = static_cast<int32_t>(j);
    slots_filled = true;
  };
  for (size_t k = 0; k < K; ++k) {
    const uint32_t* begin = members_.data() + member_begin_[k];
    const size_t count = member_begin_[k + 1] - member_begin_[k];
    if (count == 0) {
      log_sums[k] = kNegInf;
      continue;
    }
    const double remainder = mass_[k] - listed_mass[k];
    double unlisted;
    if (remainder >= kTrustedRemainder * mass_[k]) {
      unlisted = std::exp(peak_[k] - shift) * remainder;
    } else {  // most of the class's baseline mass is listed: sum the rest directly
      fill_slots();
      unlisted = 0.0;
      for (size_t m = 0; m < count; ++m) {
        if (slot[begin[m]] < 0) unlisted += std::exp(baseline_[begin[m]] - shift);
      }
    }
    const double total = unlisted + log_sums[k];
    if (total >= kTrustedSum) {
      log_sums[k] = std::log(total);
      continue;
    }
    fill_slots();  // every member, listed or not, about the class's own maximum
    log_sums[k] = OwnPeakLogSum(shift, [&](auto f) {
      for (size_t m = 0; m < count; ++m) {
        const int32_t j = slot[begin[m]];
        f(j >= 0 ? value[j] : baseline_[begin[m]]);
      }
    });
  }
  if (slots_filled) {
    for (size_t j = 0; j < n; ++j) slot[out.exemplars[j]] = -1;
  }
  return offset + shift;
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

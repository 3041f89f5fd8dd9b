// kernels/class_log_sums.h
// The class sums of the posterior (SPEC section 3; paper eq. 4): per class k,
// ln sum_{i in class k} p(z | C_i) from a LikelihoodOutput in any of its forms, without
// expanding a listed form to E entries.
//
// kSparse (sparse_exact): every unlisted exemplar i sits at baseline[i] + offset, so the class
// sum is e^offset (U_k + L_k), with the listed mass L_k = sum_{listed j in k} e^(v_j - offset)
// (one SIMD exp per listed exemplar) and the unlisted mass U_k = S_k - W_k: S_k the class's
// whole baseline mass (built once), W_k the baseline mass of its listed exemplars (a look-up
// per listed exemplar, no exp). The subtraction is exact enough while U_k keeps >= 2^-10 of S_k
// (relative error <= (listed + 2) * eps * 2^10, ~3e-11 at 300 listed); below that the unlisted
// exemplars of the class are summed directly. Cost per patch: O(listed + K) and those rare
// per-class passes, against E exps for the dense form (KITTI: ~150 listed of 4,693). L_k and W_k
// come from one SIMD pass over the list (ListedClassExpSums, kernels/class_posterior.h): per
// vector of listed exemplars their values, two gathers of their classes and weights from one
// interleaved table, the exps, and per class a compare and two masked adds; nothing is copied.
//
// Precision as kernels/class_posterior.h: exps within 1 ulp of std::exp, another summation
// order than the scalar reference; a class whose sum about the overall maximum falls below
// 1e-200 (where exps lose precision or flush) is summed about its own maximum, as the reference
// does.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/likelihood_evaluator.h"

namespace ul::kernels {

/// Immutable after construction; Compute() is thread-safe (per-thread scratch).
class ClassLogSums {
 public:
  /// `exemplar_class[i] < num_classes`. `sparse_baseline`: the evaluator's SparseBaseline()
  /// (E entries, must outlive this), or empty when its outputs are never kSparse.
  ClassLogSums(std::span<const uint16_t> exemplar_class, size_t num_classes,
               std::span<const double> sparse_baseline);

  /// log_sums[k] = ln sum_{i in class k} exp(ln p(z | C_i)) - shift, -infinity for a class
  /// whose exemplars are all discarded or that has none; returns `shift` (finite), a common
  /// reference near the largest log-likelihood, so that the sums keep their precision (the
  /// posterior needs only their differences). log_sums.size() == num_classes; `out` from the
  /// evaluator whose SparseBaseline() this was built with, for a model of these classes.
  double Compute(const LikelihoodOutput& out, std::span<double> log_sums) const;

  size_t num_classes() const { return num_classes_; }

 private:
  double ComputeListed(const LikelihoodOutput& out, std::span<double> log_sums) const;

  std::span<const uint16_t> class_;  ///< per exemplar (the model's, which outlives this)
  size_t num_classes_;
  std::span<const double> baseline_;
  // Per exemplar its weight e^(baseline_i - peak of its class) (its share of W_k; 0 without a
  // sparse baseline) and its class, interleaved (ExemplarWeightClassTable), for the SIMD pass
  // over a list. kSparse only: per class its baseline peak and sum_i e^(baseline_i - peak)
  // (S_k), the largest peak, and members by class.
  std::vector<double> table_;
  std::vector<double> peak_, mass_;
  double top_peak_ = 0.0;
  std::vector<uint32_t> member_begin_, members_;
};

/// The dense form's sums (what Compute() does for kDense): log_sums[k] for k < log_sums.size()
/// over E = log_lik.size() exemplars, relative to the returned shift (the overall maximum; 0
/// when every entry is -infinity), by SIMD exps.
double DenseClassLogSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                       std::span<double> log_sums);

/// posterior[k] holds a class log-sum (Compute(), DenseClassLogSums(); any common shift);
/// replaces it with the class posterior of eqs. (1), (4): prior_k * exp(log-sum) / n_k,
/// normalised (K logarithms and exps). Classes with prior 0, no members or a log-sum of
/// -infinity get 0; all zeros when every class does.
void PosteriorFromClassLogSums(std::span<const double> priors, std::span<const uint32_t> class_members,
                               std::span<double> posterior);

}  // namespace ul::kernels

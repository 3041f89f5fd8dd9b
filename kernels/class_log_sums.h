// kernels/class_log_sums.h
// The class sums of the posterior (SPEC section 3; paper eq. 4): per class k,
// ln sum_{i in class k} p(z | C_i) from a LikelihoodOutput in any of its forms, without
// expanding a listed form to E entries.
//
// kSparse (sparse_exact): every unlisted exemplar i sits at baseline[i] + offset. With the
// shift at or above every value and u_i = e^(baseline_i - top) (top: the largest baseline;
// built once), e^(baseline_i + offset - shift) = a u_i for one factor a per patch, so the class
// sum about the shift is T_k + sum_{listed j in k} (e^(v_j - shift) - a u_j): T_k = a V_k the
// class's whole baseline mass (V_k = sum of its u_i, built once), each listed exemplar adding
// its value's exp less its own baseline share. That is one SIMD pass over the list
// (ListedClassExpSums, kernels/class_posterior.h: per vector of listed exemplars their values,
// two gathers of their weights and classes from one interleaved table, the exps, one fused
// multiply-add, and per class a compare and a masked add; nothing copied) and K multiply-adds:
// O(listed + K) a patch, no per-class exp, against E exps for the dense form (KITTI: ~150
// listed of 4,693). The terms' magnitudes sum to at most 2 T_k + the class sum, so while the
// sum keeps >= 2^-9 of T_k its relative error is <= ~(listed + 4) * 2^-53 * (2^10 + 1) (~3e-11 at
// 300 listed); below that (listed exemplars that held most of the class's baseline mass lost
// it) the class is summed directly, unlisted members by weight, listed ones by exp.
//
// kDense and kSurvivors (the full kernels, the bail-outs): one SIMD pass over the values
// (ClassExpSums / ListedClassExpSums) about a shift sampled from the first 16 values, the pass
// finding the true maximum beside the sums (one max per vector; kSurvivors: each class's peak,
// one masked max per class and vector). The sample is a lower bound of the maximum; while the
// maximum is at most 300 nats above it every exp is <= e^300 (sums < E e^300, no overflow,
// linear scores < 1e200) and the precision is the same as about the maximum: each exp within
// 1 ulp of std::exp wherever it is normal, and the trust rule below holds for any shift. Past
// 300 nats (a sample far below the best, or all -infinity) the pass runs again about the
// maximum. One read of the E values instead of two (KITTI: 37 KB a patch), the whole step being
// that pass (~90% of it on KITTI's 100 patches of 02).
//
// Precision as kernels/class_posterior.h: exps within 1 ulp of std::exp, another summation
// order than the scalar reference. A class whose sum about the shift falls below 1e-200 (exps
// that lost precision or flushed, < 2.3e-308 each, so < E * 2.3e-308 in all: under 1e-100 of the
// sum once it is >= 1e-200) is summed about its own maximum, as the reference does: a class
// without exemplars gets -infinity at no cost; for kDense and kSurvivors the others take SIMD
// passes (ClassPeaks, unless the survivors' peaks came with the sums; then
// ClassExpSumsAboutShifts, each class about its own peak, where its sum is >= 1 and nothing that
// counts flushes), only when some class with a value needs it; a class the bail-out discarded
// whole (no survivor, peak -infinity) costs nothing. kSparse sums such a class from its members.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/likelihood_evaluator.h"

namespace ul::kernels {

/// Immutable after construction; Compute() and Posterior() are thread-safe (per-thread scratch).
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

  /// The class posterior of eqs. (1), (4) from `out`: the same as Compute() then
  /// PosteriorFromClassLogSums(priors, class_members, posterior), to rounding (~1e-15
  /// relative). With every counted class's sum trusted (>= 1e-200 about the shift; a class
  /// whose exemplars the bail-out all discarded counts for nothing) it is linear, prior_k s_k /
  /// n_k normalised: no logarithm or exp per class (2K libm calls and K exps fewer a patch),
  /// whatever the form.
  void Posterior(const LikelihoodOutput& out, std::span<const double> priors,
                 std::span<const uint32_t> class_members, std::span<double> posterior) const;

  size_t num_classes() const { return num_classes_; }

 private:
  // sums[k] = class k's sum of exp(ln p(z | C_i) - shift) for any form (not yet trusted below
  // 1e-200), and for kSurvivors peaks[k] its largest survivor (-infinity: none); returns the
  // shift, -infinity (sums unset) when every exemplar was discarded.
  double Sums(const LikelihoodOutput& out, std::span<double> sums, std::span<double> peaks) const;
  // Sums()' sums and peaks (shift finite) to Compute()'s log-sums: own peaks where a sum is too
  // small to trust.
  void SumsToLogSums(const LikelihoodOutput& out, double shift, std::span<const double> peaks,
                     std::span<double> sums) const;
  // kSparse: Sums().
  double SparseSums(const LikelihoodOutput& out, std::span<double> sums) const;
  // kSparse: class k's log-sum about its own maximum, less the shift.
  double SparseOwnPeakLogSum(const LikelihoodOutput& out, size_t k, double shift) const;
  // Per-thread scratch of num_classes_ entries for Sums()' peaks.
  std::span<double> Peaks() const;
  // Per-thread listed slots, E entries of -1.
  std::vector<int32_t>& Slots() const;

  std::span<const uint16_t> class_;  ///< per exemplar (the model's, which outlives this)
  size_t num_classes_;
  std::span<const double> baseline_;
  std::vector<uint32_t> class_size_;  ///< exemplars per class
  // Per exemplar its class and, kSparse, its weight u_i = e^(baseline_i - top_peak_),
  // interleaved (ExemplarWeightClassTable) for the SIMD pass over a list. kSparse only: per class
  // V_k = the sum of its u_i, the largest baseline, and members by class.
  std::vector<double> table_;
  std::vector<double> mass_;
  double top_peak_ = 0.0;
  std::vector<uint32_t> member_begin_, members_;
};

/// The dense form's sums (what Compute() does for kDense): log_sums[k] for k < log_sums.size()
/// over E = log_lik.size() exemplars, relative to the returned shift (the overall maximum; 0
/// when every entry is -infinity), by SIMD exps. `class_members` (exemplars per class, or empty:
/// not known) spares the classes without exemplars the own-peak passes.
double DenseClassLogSums(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                         std::span<double> log_sums, std::span<const uint32_t> class_members = {});

/// posterior[k] holds a class log-sum (Compute(), DenseClassLogSums(); any common shift);
/// replaces it with the class posterior of eqs. (1), (4): prior_k * exp(log-sum) / n_k,
/// normalised (K logarithms and exps). Classes with prior 0, no members or a log-sum of
/// -infinity get 0; all zeros when every class does.
void PosteriorFromClassLogSums(std::span<const double> priors, std::span<const uint32_t> class_members,
                               std::span<double> posterior);

}  // namespace ul::kernels

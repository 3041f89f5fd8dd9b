// kernels/kernel_comparison.h
// Runs every likelihood kernel on the same patches and compares speed and outcome with
// scalar_full: what `urbanlabel bench kernels` prints and bench/kernels_bench.cc reuses
// (SPEC sections 4 and 7). Class posterior by paper eqs. (1) and (4).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "kernels/likelihood_evaluator.h"

namespace ul::kernels {

/// p(C^k | z) for k < num_classes with uniform class priors and the class likelihood the mean
/// of its exemplars' likelihoods (eq. 4), by log-sum-exp. Discarded exemplars (-inf) add
/// nothing; a class without exemplars gets 0. Sums to 1 when any likelihood is finite.
std::vector<double> ClassPosterior(std::span<const uint16_t> exemplar_class, uint32_t num_classes,
                                   std::span<const double> log_lik);

struct KernelRunStats {
  LikelihoodKernel kernel;
  double seconds_per_pass = 0;      ///< thread CPU seconds, median over passes over all patches
  double patches_per_s = 0;
  /// Patches per second up to the class posterior: the kernel, then eq. (4) from its output
  /// form (kernels/class_log_sums.h), as the classifier runs it. Median pass, thread CPU time.
  double posterior_patches_per_s = 0;
  double speedup = 0;               ///< over scalar_full, same run
  double terms_evaluated = 0;       ///< share of the E * V * patches exemplar-word terms summed
  double top_class_agreement = 0;   ///< share of patches whose arg-max class equals scalar_full's
  double max_posterior_diff = 0;    ///< max over patches and classes of |p - p_scalar_full|
  std::string simd_target;          ///< Highway target the dispatch ran
};

struct KernelComparisonOptions {
  BailoutOptions bailout;
  std::vector<LikelihoodKernel> kernels = AllLikelihoodKernels();  ///< scalar_full is always run
  /// Per kernel, for its kernel passes and again for its passes up to the posterior: passes
  /// repeat until this much CPU time has passed, spread over the rounds.
  double min_seconds = 0.3;
  /// Rounds: each kernel is timed once per round, kernels in turn, so that all of them sample
  /// the same stretch of a shared machine's load; every kernel runs at least one pass a round.
  int min_passes = 3;
};

/// Times each kernel (EvaluateBatch over all patches per pass; median pass over the rounds, in
/// thread CPU time so that other processes on a shared machine do not count) and compares its
/// outputs with scalar_full's. The model must be valid; patches as for Evaluate().
std::vector<KernelRunStats> CompareKernels(const ExemplarModel& model,
                                           const std::vector<std::vector<uint32_t>>& patches,
                                           const KernelComparisonOptions& options);

}  // namespace ul::kernels

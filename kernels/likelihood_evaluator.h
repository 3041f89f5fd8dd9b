// kernels/likelihood_evaluator.h
// One interface over every exemplar log-likelihood kernel (scalar/SIMD, full/bail-out, sparse),
// so the classifier picks one by config and benchmarks compare them (SPEC section 4).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "kernels/exemplar_model.h"

namespace ul::kernels {

enum class LikelihoodKernel {
  kScalarFull,     ///< "scalar_full": every exemplar, every word (the reference)
  kScalarBailout,  ///< "scalar_bailout": lockstep blocks, Bennett-bound bail-out, plain C++
  kSimdFull,       ///< "simd_full": exemplars across SIMD lanes, every word
  kSimdBailout,    ///< "simd_bailout": SIMD lockstep with batched bounds and compaction
  kSparseExact,    ///< "sparse_exact": per-exemplar constant + inverted-index corrections
};

/// "scalar_full", "scalar_bailout", "simd_full", "simd_bailout", "sparse_exact".
const char* LikelihoodKernelName(LikelihoodKernel kernel);
std::optional<LikelihoodKernel> ParseLikelihoodKernel(std::string_view name);
std::vector<LikelihoodKernel> AllLikelihoodKernels();

/// Bail-out settings (paper Sect. 5.6, SPEC section 4).
struct BailoutOptions {
  double epsilon = 1e-6;    ///< discard when P(trailing exemplar catches up) < epsilon
  bool hoeffding = false;   ///< Hoeffding instead of Bennett (cruder)
  uint32_t block_words = 0; ///< touched words per lockstep block; 0 picks a default (32)
                            ///< (kernels/bailout_schedule.h)
  /// Extra nats added to every threshold: discard only when the exemplar is unlikely to end
  /// within this many nats of the best.
  double margin_nats = 0.0;
  /// Class-aware discard rule for eq. (4), whose class likelihood is the mean over the class's
  /// exemplars: discard only exemplars unlikely to end within ln(K n_max / tolerance) nats of
  /// the best (K classes, n_max exemplars in the largest), so that together the discarded
  /// exemplars move no class posterior by more than `tolerance` (uniform class priors or priors
  /// proportional to the class sizes; derivation in kernels/bailout_bounds.h). 0: the paper's
  /// test alone ("unlikely to overtake the best"), which keeps the best exemplar but not the
  /// mass of a class with many exemplars just behind it.
  double posterior_tolerance = 1e-2;
};

struct LikelihoodOutput {
  /// ln p(z | C_i) per exemplar (eq. 11), the same function as ExemplarLogLikelihoodsRef;
  /// -infinity for exemplars a bail-out kernel discarded.
  std::vector<double> log_lik;
  uint64_t terms_evaluated = 0;  ///< exemplar-word terms actually summed (E * V for full kernels)
};

/// Evaluates one model with one kernel. Built once per model (it may precompute layouts);
/// Evaluate() is const and thread-safe. The model must outlive the evaluator.
class LikelihoodEvaluator {
 public:
  virtual ~LikelihoodEvaluator() = default;
  /// `observed`: words with z_q = 1, sorted ascending, no duplicates, all < V.
  virtual void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const = 0;
  /// Several patches in one pass where the kernel profits (simd_full: each exemplar-bit load
  /// serves four patches); results equal Evaluate() on each. outs.size() ==
  /// observations.size().
  virtual void EvaluateBatch(std::span<const std::span<const uint32_t>> observations,
                             std::span<LikelihoodOutput> outs) const {
    for (size_t i = 0; i < observations.size(); ++i) Evaluate(observations[i], &outs[i]);
  }
  virtual LikelihoodKernel kind() const = 0;
};

/// The evaluator for `kernel`. The model must be valid (ValidateExemplarModel() == "").
std::unique_ptr<LikelihoodEvaluator> MakeLikelihoodEvaluator(LikelihoodKernel kernel,
                                                             const ExemplarModel& model,
                                                             const BailoutOptions& options = {});

}  // namespace ul::kernels

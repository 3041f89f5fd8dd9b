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

/// One observation's exemplar log-likelihoods ln p(z | C_i) (eq. 11), the same function as
/// ExemplarLogLikelihoodsRef, in one of three forms so that a kernel that touches few exemplars
/// need not write all E of them (writing E doubles alone outweighs sparse_exact's arithmetic on
/// a KITTI model, and every consumer's pass over E entries after it):
///  * kDense: log_lik[i] for every exemplar i (-infinity: discarded by a bail-out).
///  * kSurvivors: exemplar `exemplars[j]` has log_lik[j]; every other one was discarded
///    (-infinity). The bail-outs when they discarded any.
///  * kSparse: exemplar `exemplars[j]` has log_lik[j]; every other exemplar i has
///    baseline[i] + offset (sparse_exact: its all-zero constant K_i plus the touched words'
///    corrections common to all exemplars).
/// In the two listed forms `exemplars` holds distinct ids < num_exemplars, in no fixed order.
struct LikelihoodOutput {
  enum class Form : uint8_t { kDense, kSurvivors, kSparse };
  Form form = Form::kDense;
  uint32_t num_exemplars = 0;        ///< E
  std::vector<double> log_lik;       ///< E entries (kDense) or one per listed exemplar
  std::vector<uint32_t> exemplars;   ///< kSurvivors, kSparse: the listed exemplars
  std::span<const double> baseline;  ///< kSparse: E entries, owned by the evaluator
  double offset = 0.0;               ///< kSparse
  uint64_t terms_evaluated = 0;  ///< exemplar-word terms actually summed (E * V for full kernels)

  /// Every exemplar's log-likelihood, E entries, whatever the form.
  void ToDense(std::vector<double>* dense) const;
  std::vector<double> Dense() const {
    std::vector<double> dense;
    ToDense(&dense);
    return dense;
  }
  /// Sets the dense form with E entries (contents left to the caller).
  void SetDense(uint32_t E) {
    form = Form::kDense;
    num_exemplars = E;
    log_lik.resize(E);
    baseline = {};
  }
  /// Sets a listed form (kSurvivors, or kSparse with its baseline and offset) listing `ids`,
  /// with room for their values (left to the caller).
  void SetListed(Form listed_form, uint32_t E, std::span<const uint32_t> ids,
                 std::span<const double> sparse_baseline = {}, double sparse_offset = 0.0) {
    form = listed_form;
    num_exemplars = E;
    baseline = sparse_baseline;
    offset = sparse_offset;
    exemplars.assign(ids.begin(), ids.end());
    log_lik.resize(ids.size());
  }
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
  /// The baseline of this evaluator's kSparse outputs (E entries, alive as long as the
  /// evaluator); empty when it never writes that form.
  virtual std::span<const double> SparseBaseline() const { return {}; }
};

/// The evaluator for `kernel`. The model must be valid (ValidateExemplarModel() == "").
std::unique_ptr<LikelihoodEvaluator> MakeLikelihoodEvaluator(LikelihoodKernel kernel,
                                                             const ExemplarModel& model,
                                                             const BailoutOptions& options = {});

}  // namespace ul::kernels

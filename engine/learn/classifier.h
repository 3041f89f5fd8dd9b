// engine/learn/classifier.h
// The generative exemplar classifier (SPEC section 3; paper eqs. 1 and 4): class posterior
// p(C^k | z) proportional to p(C^k) (1/n_k) sum_i p(z | C_i^k), in the log domain by log-sum-exp
// over the exemplar log-likelihoods of a kernels::LikelihoodEvaluator.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/status.h"
#include "kernels/class_log_sums.h"
#include "kernels/exemplar_model.h"
#include "kernels/likelihood_evaluator.h"

namespace ul::learn {

struct ClassifierConfig {
  /// Evaluator kind: the exact sparse kernel by default (issue 6); scalar_full stays selectable.
  kernels::LikelihoodKernel kernel = kernels::LikelihoodKernel::kSparseExact;
  kernels::BailoutOptions bailout;  ///< paper: epsilon 1e-6
};

/// The first bail-out setting of `config` outside the range the likelihood evaluators require
/// (kernels::MakeLikelihoodEvaluator: bailout_epsilon in (0, 1), margin_nats and
/// posterior_tolerance >= 0), named by its config key; nullopt when all are in range.
/// ExemplarClassifier::Create and the learn config parser ("classifier" section) both check with it.
std::optional<frontend::ConfigProblem> ValidateClassifierConfig(const ClassifierConfig& config);

/// Eqs. (1), (4): posterior[k] = prior_k * mean_{i in class k} exp(log_lik[i]), normalised.
/// Exemplars with log_lik = -inf (discarded by a bail-out) contribute nothing; classes without
/// exemplars or with prior 0 get 0. Sums to 1 whenever some class has a finite score; all zeros
/// otherwise. `exemplar_class[i] < priors.size()`. Scalar reference: per class the maximum, then
/// log-sum-exp with one std::exp per exemplar.
std::vector<double> PosteriorFromLogLikelihoodsRef(std::span<const double> log_lik,
                                                   std::span<const uint16_t> exemplar_class,
                                                   std::span<const double> priors);

/// The same posterior into `posterior` (priors.size() entries), through the SIMD exp sums of
/// kernels/class_posterior.h: one shift for all classes (the overall maximum M), so E SIMD exps
/// and K logarithms: score_k = ln prior_k - ln n_k + ln sum_i exp(log_lik[i] - M). A class whose
/// sum falls below 1e-200 (every exemplar more than ~460 nats below M, where exps lose precision
/// or flush to 0) is summed about its own maximum as in the reference. Agrees with
/// PosteriorFromLogLikelihoodsRef to ~1e-13 relative (exp within 1 ulp, another summation order;
/// the reference's own rounding of peak + log(sum) is of the same size).
/// `class_members[k]`: the number of exemplars of class k. Allocates nothing.
void PosteriorFromLogLikelihoods(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                                 std::span<const double> priors, std::span<const uint32_t> class_members,
                                 std::span<double> posterior);
/// The same, counting the class members itself.
std::vector<double> PosteriorFromLogLikelihoods(std::span<const double> log_lik,
                                                std::span<const uint16_t> exemplar_class,
                                                std::span<const double> priors);

/// Exemplars per class: out[k] = #{i : exemplar_class[i] == k}, k < num_classes.
std::vector<uint32_t> ClassMemberCounts(std::span<const uint16_t> exemplar_class, size_t num_classes);

/// Owns its model; Posterior() is const and thread-safe; AddExemplar() is not (it rebuilds the
/// evaluator). Movable.
class ExemplarClassifier {
 public:
  /// kInvalidArgument when the config is out of range (ValidateClassifierConfig), the model is
  /// invalid (ValidateExemplarModel), a prior is negative or not finite, the priors sum to 0, or an exemplar's class is >= priors.size().
  static Result<ExemplarClassifier> Create(kernels::ExemplarModel model, std::vector<double> priors,
                                           const ClassifierConfig& config);

  /// Class posterior for one observation (words with z_q = 1, sorted ascending, unique, < V).
  /// kInvalidArgument otherwise.
  Result<std::vector<double>> Posterior(std::span<const uint32_t> observed) const;
  /// The same posterior into `posterior` (num_classes() entries), allocating nothing.
  Status PosteriorInto(std::span<const uint32_t> observed, std::span<double> posterior) const;
  /// PosteriorInto() for each of `observed`, into row p of `posteriors` (observed.size() x
  /// num_classes(), row-major), several patches a kernel pass (LikelihoodEvaluator::
  /// EvaluateBatch: simd_full serves four patches with each exemplar-bit load, simd_bailout
  /// batches its first block); the same posteriors as one patch at a time. Nothing is written
  /// when an observation is invalid.
  Status PosteriorsInto(std::span<const std::span<const uint32_t>> observed, std::span<double> posteriors) const;

  /// Online class update (SPEC section 3): appends a two-level exemplar for `observed`.
  Status AddExemplar(std::span<const uint32_t> observed, uint16_t class_index);

  const kernels::ExemplarModel& model() const { return *model_; }
  const std::vector<double>& priors() const { return priors_; }
  size_t num_classes() const { return priors_.size(); }
  const ClassifierConfig& config() const { return config_; }

 private:
  std::unique_ptr<kernels::ExemplarModel> model_;  // stable address: the evaluator refers to it
  void MakeEvaluator();  // evaluator_ and class_log_sums_ for the current model
  Status CheckObserved(std::span<const uint32_t> observed) const;  // sorted, unique, < V

  std::unique_ptr<kernels::LikelihoodEvaluator> evaluator_;
  std::unique_ptr<kernels::ClassLogSums> class_log_sums_;  ///< eq. (4)'s sums from its outputs
  std::vector<double> priors_;
  std::vector<uint32_t> class_members_;  ///< exemplars per class
  ClassifierConfig config_;
};

}  // namespace ul::learn

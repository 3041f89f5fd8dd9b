// engine/learn/classifier.cc
// Class posterior by log-sum-exp over exemplar likelihoods (SPEC section 3, eqs. 1 and 4).
#include "engine/learn/classifier.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/learn/exemplars.h"
#include "kernels/class_log_sums.h"

namespace ul::learn {

std::vector<double> PosteriorFromLogLikelihoodsRef(std::span<const double> log_lik,
                                                   std::span<const uint16_t> exemplar_class,
                                                   std::span<const double> priors) {
  const size_t K = priors.size();
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  // Per class: the maximum, then sum exp(l - max), so no exponent overflows or underflows to 0
  // for the leading exemplar.
  std::vector<double> peak(K, kNegInf);
  std::vector<size_t> members(K, 0);
  for (size_t i = 0; i < log_lik.size(); ++i) {
    const uint16_t k = exemplar_class[i];
    ++members[k];
    if (log_lik[i] > peak[k]) peak[k] = log_lik[i];
  }
  std::vector<double> sum(K, 0.0);
  for (size_t i = 0; i < log_lik.size(); ++i) {
    const uint16_t k = exemplar_class[i];
    if (log_lik[i] != kNegInf) sum[k] += std::exp(log_lik[i] - peak[k]);
  }
  std::vector<double> score(K, kNegInf);  // ln p(C^k) + ln((1/n_k) sum_i p(z | C_i^k))
  double best = kNegInf;
  for (size_t k = 0; k < K; ++k) {
    if (members[k] == 0 || !(priors[k] > 0.0) || peak[k] == kNegInf) continue;
    score[k] = std::log(priors[k]) + peak[k] + std::log(sum[k]) - std::log(static_cast<double>(members[k]));
    if (score[k] > best) best = score[k];
  }
  std::vector<double> posterior(K, 0.0);
  if (best == kNegInf) return posterior;
  double total = 0.0;
  for (size_t k = 0; k < K; ++k) {
    if (score[k] != kNegInf) total += posterior[k] = std::exp(score[k] - best);
  }
  for (double& p : posterior) p /= total;
  return posterior;
}

std::vector<uint32_t> ClassMemberCounts(std::span<const uint16_t> exemplar_class, size_t num_classes) {
  std::vector<uint32_t> members(num_classes, 0);
  for (uint16_t k : exemplar_class) ++members[k];
  return members;
}

void PosteriorFromLogLikelihoods(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                                 std::span<const double> priors, std::span<const uint32_t> class_members,
                                 std::span<double> posterior) {
  kernels::DenseClassLogSums(log_lik, exemplar_class, posterior);
  kernels::PosteriorFromClassLogSums(priors, class_members, posterior);
}

std::vector<double> PosteriorFromLogLikelihoods(std::span<const double> log_lik,
                                                std::span<const uint16_t> exemplar_class,
                                                std::span<const double> priors) {
  std::vector<double> posterior(priors.size());
  PosteriorFromLogLikelihoods(log_lik, exemplar_class, priors, ClassMemberCounts(exemplar_class, priors.size()),
                              posterior);
  return posterior;
}

std::optional<frontend::ConfigProblem> ValidateClassifierConfig(const ClassifierConfig& c) {
  frontend::FirstConfigProblem problem;
  problem.Check(c.bailout.epsilon > 0.0 && c.bailout.epsilon < 1.0, "bailout_epsilon", c.bailout.epsilon, "in (0, 1)");
  problem.Check(c.bailout.margin_nats >= 0.0, "margin_nats", c.bailout.margin_nats, ">= 0");
  problem.Check(c.bailout.posterior_tolerance >= 0.0, "posterior_tolerance", c.bailout.posterior_tolerance, ">= 0");
  return problem.problem();
}

Result<ExemplarClassifier> ExemplarClassifier::Create(kernels::ExemplarModel model, std::vector<double> priors,
                                                      const ClassifierConfig& config) {
  UL_RETURN_IF_ERROR(frontend::ConfigProblemStatus("ExemplarClassifier", ValidateClassifierConfig(config)));
  if (const std::string why = kernels::ValidateExemplarModel(model); !why.empty()) {
    return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier: invalid model: " + why);
  }
  double total = 0.0;
  for (size_t k = 0; k < priors.size(); ++k) {
    if (!(priors[k] >= 0.0) || !std::isfinite(priors[k])) {
      return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier: prior of class " + std::to_string(k) +
                                                     " is " + std::to_string(priors[k]) + "; expected >= 0");
    }
    total += priors[k];
  }
  if (!(total > 0.0)) return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier: the class priors sum to 0");
  for (uint16_t k : model.exemplars.exemplar_class) {
    if (k >= priors.size()) {
      return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier: an exemplar has class " + std::to_string(k) +
                                                     " but there are " + std::to_string(priors.size()) + " classes");
    }
  }
  ExemplarClassifier c;
  c.model_ = std::make_unique<kernels::ExemplarModel>(std::move(model));
  c.priors_ = std::move(priors);
  c.config_ = config;
  c.class_members_ = ClassMemberCounts(c.model_->exemplars.exemplar_class, c.priors_.size());
  c.MakeEvaluator();
  return c;
}

Status ExemplarClassifier::CheckObserved(std::span<const uint32_t> observed) const {
  const size_t V = model_->tree.num_words();
  for (size_t i = 0; i < observed.size(); ++i) {
    if (observed[i] >= V || (i > 0 && observed[i] <= observed[i - 1])) {
      return Status(ErrorCode::kInvalidArgument,
                    "ExemplarClassifier::Posterior: observed words must be sorted, unique and below " +
                        std::to_string(V) + "; entry " + std::to_string(i) + " is " + std::to_string(observed[i]));
    }
  }
  return Status::Ok();
}

Status ExemplarClassifier::PosteriorInto(std::span<const uint32_t> observed, std::span<double> posterior) const {
  UL_RETURN_IF_ERROR(CheckObserved(observed));
  if (posterior.size() != priors_.size()) {
    return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier::PosteriorInto: room for " +
                                                   std::to_string(posterior.size()) + " classes, expected " +
                                                   std::to_string(priors_.size()));
  }
  // Per thread, so the E log-likelihoods are neither allocated nor zeroed per observation.
  thread_local kernels::LikelihoodOutput out;
  evaluator_->Evaluate(observed, &out);
  class_log_sums_->Posterior(out, priors_, class_members_, posterior);
  return Status::Ok();
}

Status ExemplarClassifier::PosteriorsInto(std::span<const std::span<const uint32_t>> observed,
                                          std::span<double> posteriors) const {
  const size_t K = priors_.size();
  if (posteriors.size() != observed.size() * K) {
    return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier::PosteriorsInto: room for " +
                                                   std::to_string(posteriors.size()) + " values, expected " +
                                                   std::to_string(observed.size()) + " patches x " +
                                                   std::to_string(K) + " classes");
  }
  for (size_t p = 0; p < observed.size(); ++p) {
    if (Status s = CheckObserved(observed[p]); !s.ok()) {
      return Status(s.code(), s.message() + " (observation " + std::to_string(p) + " of " +
                                  std::to_string(observed.size()) + ")");
    }
  }
  // Passes of up to kPass patches: enough for every kernel's batching, outputs kept per thread.
  constexpr size_t kPass = 16;
  thread_local std::vector<kernels::LikelihoodOutput> outs(kPass);
  for (size_t first = 0; first < observed.size(); first += kPass) {
    const size_t n = std::min(kPass, observed.size() - first);
    evaluator_->EvaluateBatch(observed.subspan(first, n), {outs.data(), n});
    for (size_t p = 0; p < n; ++p) {
      class_log_sums_->Posterior(outs[p], priors_, class_members_, posteriors.subspan((first + p) * K, K));
    }
  }
  return Status::Ok();
}

Result<std::vector<double>> ExemplarClassifier::Posterior(std::span<const uint32_t> observed) const {
  std::vector<double> posterior(priors_.size());
  UL_RETURN_IF_ERROR(PosteriorInto(observed, posterior));
  return posterior;
}

Status ExemplarClassifier::AddExemplar(std::span<const uint32_t> observed, uint16_t class_index) {
  class_log_sums_.reset();  // they refer to the exemplar arrays that the append may reallocate
  evaluator_.reset();
  const Status s = AppendExemplar(&model_->exemplars, observed, class_index, priors_.size());
  class_members_ = ClassMemberCounts(model_->exemplars.exemplar_class, priors_.size());
  MakeEvaluator();
  return s;
}

void ExemplarClassifier::MakeEvaluator() {
  evaluator_ = kernels::MakeLikelihoodEvaluator(config_.kernel, *model_, config_.bailout);
  class_log_sums_ = std::make_unique<kernels::ClassLogSums>(model_->exemplars.exemplar_class, priors_.size(),
                                                            evaluator_->SparseBaseline());
}

}  // namespace ul::learn

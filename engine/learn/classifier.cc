// engine/learn/classifier.cc
// Class posterior by log-sum-exp over exemplar likelihoods (SPEC section 3, eqs. 1 and 4).
#include "engine/learn/classifier.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/learn/exemplars.h"
#include "kernels/class_posterior.h"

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

namespace {

// ln sum_{i in class k} exp(log_lik[i] - shift) for a class whose exps relative to the overall
// maximum `shift` are too small to trust: relative to its own maximum, as the reference does.
// Rare (every exemplar of the class trails the maximum by > ~460 nats).
double SmallClassLogSum(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class, uint16_t k,
                        double shift) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  double peak = kNegInf;
  for (size_t i = 0; i < log_lik.size(); ++i) {
    if (exemplar_class[i] == k) peak = std::max(peak, log_lik[i]);
  }
  if (peak == kNegInf) return kNegInf;
  double sum = 0.0;
  for (size_t i = 0; i < log_lik.size(); ++i) {
    if (exemplar_class[i] == k) sum += std::exp(log_lik[i] - peak);
  }
  return (peak - shift) + std::log(sum);
}

}  // namespace

void PosteriorFromLogLikelihoods(std::span<const double> log_lik, std::span<const uint16_t> exemplar_class,
                                 std::span<const double> priors, std::span<const uint32_t> class_members,
                                 std::span<double> posterior) {
  // Below this a class sum may hold exps that lost precision (subnormal or flushed, < 2.3e-308
  // each, so < E * 2.3e-308 in all): 1e-200 keeps that under 1e-100 relative.
  constexpr double kTrustedSum = 1e-200;
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  const size_t K = priors.size();
  std::fill(posterior.begin(), posterior.end(), 0.0);
  const double shift = kernels::MaxOfDoubles(log_lik.data(), log_lik.size());
  if (shift == kNegInf) return;
  kernels::ClassExpSums(log_lik.data(), exemplar_class.data(), log_lik.size(), shift, K, posterior.data());
  // Class scores relative to e^shift: ln prior_k - ln n_k + ln sum (K logs, not E exps).
  double best = kNegInf;
  for (size_t k = 0; k < K; ++k) {
    double& score = posterior[k];  // the class sum, then its score
    if (class_members[k] == 0 || !(priors[k] > 0.0)) {
      score = kNegInf;
      continue;
    }
    const double log_sum = score >= kTrustedSum
                               ? std::log(score)
                               : SmallClassLogSum(log_lik, exemplar_class, static_cast<uint16_t>(k), shift);
    score = log_sum == kNegInf ? kNegInf : std::log(priors[k] / class_members[k]) + log_sum;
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

std::vector<double> PosteriorFromLogLikelihoods(std::span<const double> log_lik,
                                                std::span<const uint16_t> exemplar_class,
                                                std::span<const double> priors) {
  std::vector<double> posterior(priors.size());
  PosteriorFromLogLikelihoods(log_lik, exemplar_class, priors, ClassMemberCounts(exemplar_class, priors.size()),
                              posterior);
  return posterior;
}

Result<ExemplarClassifier> ExemplarClassifier::Create(kernels::ExemplarModel model, std::vector<double> priors,
                                                      const ClassifierConfig& config) {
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
  c.evaluator_ = kernels::MakeLikelihoodEvaluator(config.kernel, *c.model_, config.bailout);
  return c;
}

Status ExemplarClassifier::PosteriorInto(std::span<const uint32_t> observed, std::span<double> posterior) const {
  const size_t V = model_->tree.num_words();
  for (size_t i = 0; i < observed.size(); ++i) {
    if (observed[i] >= V || (i > 0 && observed[i] <= observed[i - 1])) {
      return Status(ErrorCode::kInvalidArgument,
                    "ExemplarClassifier::Posterior: observed words must be sorted, unique and below " +
                        std::to_string(V) + "; entry " + std::to_string(i) + " is " + std::to_string(observed[i]));
    }
  }
  if (posterior.size() != priors_.size()) {
    return Status(ErrorCode::kInvalidArgument, "ExemplarClassifier::PosteriorInto: room for " +
                                                   std::to_string(posterior.size()) + " classes, expected " +
                                                   std::to_string(priors_.size()));
  }
  // Per thread, so the E log-likelihoods are neither allocated nor zeroed per observation.
  thread_local kernels::LikelihoodOutput out;
  evaluator_->Evaluate(observed, &out);
  PosteriorFromLogLikelihoods(out.log_lik, model_->exemplars.exemplar_class, priors_, class_members_, posterior);
  return Status::Ok();
}

Result<std::vector<double>> ExemplarClassifier::Posterior(std::span<const uint32_t> observed) const {
  std::vector<double> posterior(priors_.size());
  UL_RETURN_IF_ERROR(PosteriorInto(observed, posterior));
  return posterior;
}

Status ExemplarClassifier::AddExemplar(std::span<const uint32_t> observed, uint16_t class_index) {
  evaluator_.reset();  // it refers to the exemplar arrays that the append may reallocate
  const Status s = AppendExemplar(&model_->exemplars, observed, class_index, priors_.size());
  class_members_ = ClassMemberCounts(model_->exemplars.exemplar_class, priors_.size());
  evaluator_ = kernels::MakeLikelihoodEvaluator(config_.kernel, *model_, config_.bailout);
  return s;
}

}  // namespace ul::learn

// kernels/kernel_comparison.cc
// Timing and outcome comparison of the likelihood kernels against scalar_full (SPEC 4, 7).
#include "kernels/kernel_comparison.h"

#include <algorithm>
#include <ctime>
#include <cmath>
#include <limits>
#include <memory>

#include "kernels/class_log_sums.h"
#include "simd/targets.h"

namespace ul::kernels {

std::vector<double> ClassPosterior(std::span<const uint16_t> exemplar_class, uint32_t num_classes,
                                   std::span<const double> log_lik) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  std::vector<double> max_ll(num_classes, kNegInf), sum(num_classes, 0.0), count(num_classes, 0.0);
  for (size_t i = 0; i < log_lik.size(); ++i) {
    const uint16_t k = exemplar_class[i];
    count[k] += 1;
    max_ll[k] = std::max(max_ll[k], log_lik[i]);
  }
  for (size_t i = 0; i < log_lik.size(); ++i) {
    const uint16_t k = exemplar_class[i];
    if (std::isfinite(log_lik[i])) sum[k] += std::exp(log_lik[i] - max_ll[k]);
  }
  // ln p(z | C^k) = max + ln(sum / n_k); then normalise over classes.
  std::vector<double> log_class(num_classes, kNegInf);
  double top = kNegInf;
  for (uint32_t k = 0; k < num_classes; ++k) {
    if (sum[k] > 0) log_class[k] = max_ll[k] + std::log(sum[k] / count[k]);
    top = std::max(top, log_class[k]);
  }
  std::vector<double> post(num_classes, 0.0);
  if (!std::isfinite(top)) return post;
  double norm = 0;
  for (uint32_t k = 0; k < num_classes; ++k) norm += (post[k] = std::exp(log_class[k] - top));
  for (double& p : post) p /= norm;
  return post;
}

namespace {

// CPU seconds of the calling thread: on a shared machine the wall clock also counts the time
// other processes hold the core, which differs between kernels run minutes apart.
double ThreadSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Thread CPU seconds per call of `pass`, appended to `pass_s`: passes repeated until at least
// one has run and `budget_s` of CPU time has passed.
template <class Pass>
void TimePasses(double budget_s, Pass pass, std::vector<double>* pass_s) {
  const double start = ThreadSeconds();
  do {
    const double t0 = ThreadSeconds();
    pass();
    pass_s->push_back(ThreadSeconds() - t0);
  } while (ThreadSeconds() - start < budget_s);
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

std::vector<KernelRunStats> CompareKernels(const ExemplarModel& model,
                                           const std::vector<std::vector<uint32_t>>& patches,
                                           const KernelComparisonOptions& options) {
  std::vector<LikelihoodKernel> kernels = {LikelihoodKernel::kScalarFull};
  for (LikelihoodKernel k : options.kernels) {
    if (k != LikelihoodKernel::kScalarFull) kernels.push_back(k);
  }
  const auto& classes = model.exemplars.exemplar_class;
  uint32_t num_classes = 0;
  for (uint16_t c : classes) num_classes = std::max<uint32_t>(num_classes, c + 1u);
  const std::vector<std::span<const uint32_t>> spans(patches.begin(), patches.end());
  const std::vector<double> uniform_priors(num_classes, 1.0);
  std::vector<uint32_t> members(num_classes, 0);
  for (uint16_t c : classes) ++members[c];
  const double all_terms = double(model.exemplars.num_exemplars()) * model.exemplars.num_words *
                           double(patches.size());

  // Every kernel is timed in each of R = min_passes rounds, one after the other, so that all of
  // them sample the same stretch of a shared machine's load (timed one after another for
  // min_seconds each, a burst of contention lands on one kernel and moves every ratio to it).
  struct Timed {
    LikelihoodKernel kernel;
    std::unique_ptr<LikelihoodEvaluator> evaluator;
    // The class posterior (eq. 4) from the kernel's own output form, as the classifier computes
    // it (kernels/class_log_sums.h).
    std::unique_ptr<ClassLogSums> sums;
    std::vector<LikelihoodOutput> outs;
    std::vector<double> kernel_s, posterior_s;
  };
  std::vector<Timed> timed;
  for (LikelihoodKernel kernel : kernels) {
    auto evaluator = MakeLikelihoodEvaluator(kernel, model, options.bailout);
    auto sums = std::make_unique<ClassLogSums>(classes, num_classes, evaluator->SparseBaseline());
    timed.push_back({kernel, std::move(evaluator), std::move(sums),
                     std::vector<LikelihoodOutput>(patches.size()), {}, {}});
  }
  const int rounds = std::max(options.min_passes, 1);
  const double budget_s = options.min_seconds / rounds;
  std::vector<double> posterior(num_classes);
  for (int r = 0; r < rounds; ++r) {
    for (Timed& t : timed) {
      TimePasses(budget_s, [&] { t.evaluator->EvaluateBatch(spans, t.outs); }, &t.kernel_s);
      // The same again up to the class posterior of every patch.
      TimePasses(budget_s, [&] {
        t.evaluator->EvaluateBatch(spans, t.outs);
        for (const LikelihoodOutput& out : t.outs) {
          t.sums->Posterior(out, uniform_priors, members, posterior);
        }
      }, &t.posterior_s);
    }
  }

  std::vector<std::vector<double>> ref_post;
  std::vector<size_t> ref_top;
  std::vector<KernelRunStats> stats;
  for (const Timed& t : timed) {
    const LikelihoodKernel kernel = t.kernel;
    const std::vector<LikelihoodOutput>& outs = t.outs;
    const double kernel_s = Median(t.kernel_s);
    const double posterior_s = Median(t.posterior_s);
    KernelRunStats s;
    s.kernel = kernel;
    s.seconds_per_pass = kernel_s;
    s.posterior_patches_per_s = patches.size() / std::max(posterior_s, 1e-12);
    s.patches_per_s = patches.size() / std::max(s.seconds_per_pass, 1e-12);
    s.simd_target = simd::DispatchedTargetName();
    double terms = 0, agree = 0;
    for (size_t i = 0; i < patches.size(); ++i) {
      terms += double(outs[i].terms_evaluated);
      const auto post = ClassPosterior(classes, num_classes, outs[i].Dense());
      const size_t top = std::max_element(post.begin(), post.end()) - post.begin();
      if (kernel == LikelihoodKernel::kScalarFull) {
        ref_post.push_back(post);
        ref_top.push_back(top);
      }
      agree += top == ref_top[i];
      for (uint32_t k = 0; k < num_classes; ++k) {
        s.max_posterior_diff = std::max(s.max_posterior_diff, std::abs(post[k] - ref_post[i][k]));
      }
    }
    s.terms_evaluated = all_terms > 0 ? terms / all_terms : 0;
    s.top_class_agreement = patches.empty() ? 1.0 : agree / patches.size();
    s.speedup = stats.empty() ? 1.0 : stats[0].seconds_per_pass / std::max(s.seconds_per_pass, 1e-12);
    stats.push_back(s);
  }
  return stats;
}

}  // namespace ul::kernels

#include "kernels/likelihood_evaluator.h"

#include "engine/status.h"

namespace ul::kernels {
namespace {

struct KernelName {
  LikelihoodKernel kernel;
  const char* name;
};
constexpr KernelName kNames[] = {
    {LikelihoodKernel::kScalarFull, "scalar_full"},
    {LikelihoodKernel::kScalarBailout, "scalar_bailout"},
    {LikelihoodKernel::kSimdFull, "simd_full"},
    {LikelihoodKernel::kSimdBailout, "simd_bailout"},
    {LikelihoodKernel::kSparseExact, "sparse_exact"},
};

// scalar_full: the reference, E x V terms per observation.
class ScalarFullEvaluator final : public LikelihoodEvaluator {
 public:
  explicit ScalarFullEvaluator(const ExemplarModel& model) : model_(model) {}
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    out->log_lik.resize(model_.exemplars.num_exemplars());
    ExemplarLogLikelihoodsRef(model_, observed, out->log_lik.data());
    out->terms_evaluated = uint64_t{model_.exemplars.num_exemplars()} * model_.exemplars.num_words;
  }
  LikelihoodKernel kind() const override { return LikelihoodKernel::kScalarFull; }

 private:
  const ExemplarModel& model_;
};

}  // namespace

const char* LikelihoodKernelName(LikelihoodKernel kernel) {
  for (const auto& k : kNames) {
    if (k.kernel == kernel) return k.name;
  }
  return "unknown";
}

std::optional<LikelihoodKernel> ParseLikelihoodKernel(std::string_view name) {
  for (const auto& k : kNames) {
    if (name == k.name) return k.kernel;
  }
  return std::nullopt;
}

std::vector<LikelihoodKernel> AllLikelihoodKernels() {
  std::vector<LikelihoodKernel> all;
  for (const auto& k : kNames) all.push_back(k.kernel);
  return all;
}

std::unique_ptr<LikelihoodEvaluator> MakeLikelihoodEvaluator(LikelihoodKernel kernel,
                                                             const ExemplarModel& model,
                                                             const BailoutOptions& /*options*/) {
  UL_CHECK(ValidateExemplarModel(model).empty());
  switch (kernel) {
    case LikelihoodKernel::kScalarFull:
      return std::make_unique<ScalarFullEvaluator>(model);
    default:
      // The fast kernels land with the likelihood-kernels issue; until then the reference serves.
      return std::make_unique<ScalarFullEvaluator>(model);
  }
}

}  // namespace ul::kernels

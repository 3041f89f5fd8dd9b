// kernels/likelihood_evaluator.cc
// The five exemplar log-likelihood kernels behind one interface (SPEC section 4): the scalar
// reference, scalar and SIMD lockstep bail-out, SIMD full evaluation and exact sparse.
#include "kernels/likelihood_evaluator.h"

#include <algorithm>
#include <numeric>

#include "engine/status.h"
#include "kernels/bailout_kernels.h"
#include "kernels/bailout_schedule.h"
#include "kernels/lockstep_kernels.h"
#include "kernels/sparse_exact.h"
#include "kernels/word_term_tables.h"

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

// Words per simd_full block: the float error of block-then-total summation grows with
// block + V / block, smallest near sqrt(V).
constexpr size_t kFullBlockWords = 64;

// simd_full: all exemplars across lanes, every word in vocabulary order (cost model in
// kernels/lockstep_kernels.h).
class SimdFullEvaluator final : public LikelihoodEvaluator {
 public:
  explicit SimdFullEvaluator(const ExemplarModel& model)
      : tables_(model), layout_(MakeLockstepLayout(tables_)), words_(tables_.num_words()) {
    std::iota(words_.begin(), words_.end(), 0u);
  }
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    const uint32_t V = tables_.num_words(), E = tables_.num_exemplars();
    std::vector<uint8_t> z(V, 0);
    for (uint32_t q : observed) z[q] = 1;
    std::vector<const float*> rows(V);
    for (uint32_t q = 0; q < V; ++q) {
      const int32_t p = tables_.Parent(q);
      rows[q] = tables_.Row(WordState(z[q], p >= 0 && z[p]), q);
    }
    std::vector<float> totals(tables_.padded_exemplars(), 0.0f);
    for (size_t begin = 0; begin < V; begin += kFullBlockWords) {
      const size_t n = std::min<size_t>(kFullBlockWords, V - begin);
      LockstepAccumulateAll(layout_, &words_[begin], &rows[begin], n, totals.data());
    }
    out->log_lik.assign(totals.begin(), totals.begin() + E);
    out->terms_evaluated = uint64_t{E} * V;
  }
  LikelihoodKernel kind() const override { return LikelihoodKernel::kSimdFull; }

 private:
  WordTermTables tables_;
  LockstepLayout layout_;
  std::vector<uint32_t> words_;
};

// scalar_bailout and simd_bailout share the tables and the schedule (same blocks, thresholds).
class BailoutEvaluator final : public LikelihoodEvaluator {
 public:
  BailoutEvaluator(LikelihoodKernel kind, const ExemplarModel& model, const BailoutOptions& options)
      : kind_(kind), model_(model), tables_(model), schedule_(tables_, options) {}
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    if (kind_ == LikelihoodKernel::kScalarBailout) {
      ScalarBailout(model_, tables_, schedule_, observed, out);
    } else {
      const std::span<const uint32_t> one[1] = {observed};
      SimdBailoutBatch(tables_, schedule_, one, {out, 1});
    }
  }
  void EvaluateBatch(std::span<const std::span<const uint32_t>> observations,
                     std::span<LikelihoodOutput> outs) const override {
    if (kind_ == LikelihoodKernel::kScalarBailout) {
      LikelihoodEvaluator::EvaluateBatch(observations, outs);
    } else {
      SimdBailoutBatch(tables_, schedule_, observations, outs);
    }
  }
  LikelihoodKernel kind() const override { return kind_; }

 private:
  LikelihoodKernel kind_;
  const ExemplarModel& model_;
  WordTermTables tables_;
  BailoutSchedule schedule_;
};

class SparseExactEvaluator final : public LikelihoodEvaluator {
 public:
  explicit SparseExactEvaluator(const ExemplarModel& model) : tables_(model), index_(model, tables_) {}
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    index_.Evaluate(observed, out);
  }
  LikelihoodKernel kind() const override { return LikelihoodKernel::kSparseExact; }

 private:
  WordTermTables tables_;
  SparseExactIndex index_;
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
                                                             const BailoutOptions& options) {
  UL_CHECK(ValidateExemplarModel(model).empty());
  UL_CHECK(options.epsilon > 0.0 && options.epsilon < 1.0 && options.margin_nats >= 0.0);
  switch (kernel) {
    case LikelihoodKernel::kScalarFull:
      return std::make_unique<ScalarFullEvaluator>(model);
    case LikelihoodKernel::kSimdFull:
      return std::make_unique<SimdFullEvaluator>(model);
    case LikelihoodKernel::kScalarBailout:
    case LikelihoodKernel::kSimdBailout:
      return std::make_unique<BailoutEvaluator>(kernel, model, options);
    case LikelihoodKernel::kSparseExact:
      return std::make_unique<SparseExactEvaluator>(model);
  }
  UL_CHECK(false && "unknown LikelihoodKernel");
  return nullptr;
}

}  // namespace ul::kernels

// kernels/likelihood_evaluator.cc
// The five exemplar log-likelihood kernels behind one interface (SPEC section 4): the scalar
// reference, scalar and SIMD lockstep bail-out, SIMD full evaluation and exact sparse.
#include "kernels/likelihood_evaluator.h"

#include <algorithm>
#include <limits>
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

// scalar_full: the reference, E x V terms per observation. Cost model: V * L logarithms
// (ComputeWordTerms, in double), then E * V byte level loads and double adds over the
// exemplar-major levels (6.9 MB for the paper-sized model, streamed once per patch): ~4 ms a
// patch here, bound by the serial double adds and the level stream.
class ScalarFullEvaluator final : public LikelihoodEvaluator {
 public:
  explicit ScalarFullEvaluator(const ExemplarModel& model) : model_(model) {}
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    out->SetDense(static_cast<uint32_t>(model_.exemplars.num_exemplars()));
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
// kernels/lockstep_kernels.h). Two levels: a per-observation constant plus one masked add per
// term, four patches per pass; more levels: a table look-up per term.
class SimdFullEvaluator final : public LikelihoodEvaluator {
 public:
  explicit SimdFullEvaluator(const ExemplarModel& model)
      : tables_(model), layout_(MakeLockstepLayout(tables_)), words_(tables_.num_words()) {
    std::iota(words_.begin(), words_.end(), 0u);
  }
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    const std::span<const uint32_t> one[1] = {observed};
    EvaluateBatch(one, {out, 1});
  }
  void EvaluateBatch(std::span<const std::span<const uint32_t>> observations,
                     std::span<LikelihoodOutput> outs) const override {
    const uint32_t V = tables_.num_words(), E = tables_.num_exemplars();
    std::vector<const float*> rows(V);
    std::vector<float> totals[kMaskedSumPatches], weights[kMaskedSumPatches];
    for (size_t i = 0, P = 0; i < observations.size(); i += P) {
      P = tables_.level_bits() == 1 ? std::min(kMaskedSumPatches, observations.size() - i) : 1;
      double base[kMaskedSumPatches] = {};
      float* total_ptr[kMaskedSumPatches];
      for (size_t p = 0; p < P; ++p) {
        RowsFor(observations[i + p], rows.data());
        totals[p].assign(tables_.padded_exemplars(), 0.0f);
        total_ptr[p] = totals[p].data();
        if (tables_.level_bits() == 1) {
          weights[p].resize(V);
          for (uint32_t q = 0; q < V; ++q) {
            base[p] += rows[q][0];
            weights[p][q] = static_cast<float>(double(rows[q][1]) - double(rows[q][0]));
          }
        }
      }
      for (size_t begin = 0; begin < V; begin += kFullBlockWords) {
        const size_t n = std::min<size_t>(kFullBlockWords, V - begin);
        if (tables_.level_bits() == 1) {
          const float* w[kMaskedSumPatches];
          for (size_t p = 0; p < P; ++p) w[p] = weights[p].data() + begin;
          LockstepMaskedSumAll(layout_, &words_[begin], n, w, P, total_ptr);
        } else {
          LockstepAccumulateAll(layout_, &words_[begin], &rows[begin], n, total_ptr[0],
                                total_ptr[0]);
        }
      }
      for (size_t p = 0; p < P; ++p) {
        LikelihoodOutput& out = outs[i + p];
        out.SetDense(E);
        for (uint32_t e = 0; e < E; ++e) out.log_lik[e] = base[p] + totals[p][e];
        out.terms_evaluated = uint64_t{E} * V;
      }
    }
  }
  LikelihoodKernel kind() const override { return LikelihoodKernel::kSimdFull; }

 private:
  // Term row of every word for this observation.
  void RowsFor(std::span<const uint32_t> observed, const float** rows) const {
    const uint32_t V = tables_.num_words();
    std::vector<uint8_t> z(V, 0);
    for (uint32_t q : observed) z[q] = 1;
    for (uint32_t q = 0; q < V; ++q) {
      const int32_t p = tables_.Parent(q);
      rows[q] = tables_.Row(WordState(z[q], p >= 0 && z[p]), q);
    }
  }

  WordTermTables tables_;
  LockstepLayout layout_;
  std::vector<uint32_t> words_;
};

// scalar_bailout and simd_bailout share the tables and the schedule (same blocks, thresholds).
class BailoutEvaluator final : public LikelihoodEvaluator {
 public:
  BailoutEvaluator(LikelihoodKernel kind, const ExemplarModel& model, const BailoutOptions& options)
      : kind_(kind), tables_(model), schedule_(tables_, model.exemplars.exemplar_class, options) {}
  void Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const override {
    if (kind_ == LikelihoodKernel::kScalarBailout) {
      ScalarBailout(tables_, schedule_, observed, out);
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
  std::span<const double> SparseBaseline() const override { return tables_.ZeroObservationLogLik(); }

 private:
  WordTermTables tables_;
  SparseExactIndex index_;
};

}  // namespace

void LikelihoodOutput::ToDense(std::vector<double>* dense) const {
  if (form == Form::kDense) {
    dense->assign(log_lik.begin(), log_lik.end());
    return;
  }
  if (form == Form::kSparse) {
    UL_CHECK(baseline.size() == num_exemplars);
    dense->resize(num_exemplars);
    for (uint32_t i = 0; i < num_exemplars; ++i) (*dense)[i] = baseline[i] + offset;
  } else {
    dense->assign(num_exemplars, -std::numeric_limits<double>::infinity());
  }
  for (size_t j = 0; j < exemplars.size(); ++j) (*dense)[exemplars[j]] = log_lik[j];
}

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
  UL_CHECK(options.epsilon > 0.0 && options.epsilon < 1.0 && options.margin_nats >= 0.0 &&
           options.posterior_tolerance >= 0.0);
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

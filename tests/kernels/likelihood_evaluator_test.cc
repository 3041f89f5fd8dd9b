// Compares every likelihood kernel with the scalar reference (ExemplarLogLikelihoodsRef), once
// per compiled Highway target, on random models whose vocabulary and exemplar counts straddle
// the vector widths (1..64 lanes' worth), with 1, 2 and up to 16 levels, FP = 0 and FP > 0.
// Tolerances: the reference sums floats in double; the SIMD and bail-out kernels sum the same
// float terms (all <= 0) in float, block by block, so their relative error is at most
// (block + V / block) * 2^-24 < 1e-5 for these sizes; sparse_exact sums in double (~1e-12).
// The two bail-out kernels must agree exactly (same survivors, bit-identical totals), since
// they implement one summation order and one set of float tests (kernels/bailout_schedule.h).
#include "kernels/likelihood_evaluator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "hwy/tests/hwy_gtest.h"
#include "kernels/kernel_comparison.h"
#include "kernels/random_model.h"
#include "kernels/word_term_tables.h"

namespace ul::kernels {
namespace {

struct Case {
  uint32_t words, exemplars, levels;
  float fp;
};

std::vector<Case> Cases() {
  std::vector<Case> cases;
  const uint32_t sizes[] = {1, 3, 15, 16, 17, 31, 33, 64, 100};
  for (size_t i = 0; i < std::size(sizes); ++i) {
    const uint32_t levels[] = {2, 16, 5, 1};
    // Vocabulary and exemplar counts both straddle the widths, paired so every size of each
    // meets several of the other.
    for (size_t j : {i, (i + 3) % std::size(sizes), (i + 7) % std::size(sizes)}) {
      cases.push_back({sizes[i] == 1 ? 1u : sizes[i] * 3 - 1, sizes[j], levels[(i + j) % 4],
                       (i + j) % 2 ? 0.0f : 0.05f});
    }
  }
  cases.push_back({257, 33, 2, 0.0f});
  cases.push_back({300, 70, 16, 0.0f});
  return cases;
}

std::vector<std::vector<uint32_t>> Observations(const ExemplarModel& m, const RandomModelOptions& o) {
  std::vector<std::vector<uint32_t>> obs;
  for (uint64_t k = 0; k < 6; ++k) obs.push_back(RandomObservation(m, o, k));
  obs.push_back({});  // the all-zero observation
  std::vector<uint32_t> all(m.exemplars.num_words);
  for (uint32_t q = 0; q < all.size(); ++q) all[q] = q;
  obs.push_back(all);
  return obs;
}

RandomModelOptions ModelOptions(uint32_t words, uint32_t exemplars, uint64_t seed) {
  RandomModelOptions o;
  o.num_words = words;
  o.num_exemplars = exemplars;
  o.seed = seed;
  return o;
}

// The exemplars off the base level (the most frequent, ties to the lowest) of some touched word
// (observed, or a child of an observed one): those sparse_exact must list, ascending.
std::vector<uint32_t> ReachedExemplars(const ExemplarModel& m, const std::vector<uint32_t>& obs) {
  const auto& ex = m.exemplars;
  const WordTermTables tables(m);
  std::vector<TouchedWord> touched;
  tables.FindTouched(obs, &touched);
  std::vector<bool> reached(ex.num_exemplars(), false);
  for (const TouchedWord& t : touched) {
    std::vector<uint32_t> count(ex.num_levels, 0);
    for (size_t e = 0; e < ex.num_exemplars(); ++e) ++count[ex.level(e, t.word)];
    const auto base = std::max_element(count.begin(), count.end()) - count.begin();
    for (size_t e = 0; e < ex.num_exemplars(); ++e) {
      if (ex.level(e, t.word) != base) reached[e] = true;
    }
  }
  std::vector<uint32_t> ids;
  for (uint32_t e = 0; e < reached.size(); ++e) {
    if (reached[e]) ids.push_back(e);
  }
  return ids;
}

double RelErr(double got, double want) { return std::abs(got - want) / std::max(1.0, std::abs(want)); }

class LikelihoodKernelTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(LikelihoodKernelTest);

TEST_P(LikelihoodKernelTest, EveryKernelMatchesScalarReference) {
  for (const Case& c : Cases()) {
    RandomModelOptions o;
    o.num_words = c.words;
    o.num_exemplars = c.exemplars;
    o.num_levels = c.levels;
    o.false_positive = c.fp;
    o.min_words = 4;
    o.max_words = 24;
    o.seed = c.words * 1000 + c.exemplars;
    const ExemplarModel model = RandomExemplarModel(o);
    ASSERT_EQ(ValidateExemplarModel(model), "");
    BailoutOptions bo;
    bo.block_words = c.words % 2 ? 4 : 0;  // many small blocks, or the default
    auto simd_full = MakeLikelihoodEvaluator(LikelihoodKernel::kSimdFull, model, bo);
    auto sparse = MakeLikelihoodEvaluator(LikelihoodKernel::kSparseExact, model, bo);
    auto scalar_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kScalarBailout, model, bo);
    auto simd_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kSimdBailout, model, bo);
    for (const auto& obs : Observations(model, o)) {
      SCOPED_TRACE(testing::Message() << "V=" << c.words << " E=" << c.exemplars << " L="
                                      << c.levels << " FP=" << c.fp << " |z|=" << obs.size());
      std::vector<double> want(model.exemplars.num_exemplars());
      ExemplarLogLikelihoodsRef(model, obs, want.data());
      const size_t best = std::max_element(want.begin(), want.end()) - want.begin();
      LikelihoodOutput full, sp, sb, vb;
      simd_full->Evaluate(obs, &full);
      sparse->Evaluate(obs, &sp);
      scalar_bail->Evaluate(obs, &sb);
      simd_bail->Evaluate(obs, &vb);
      ASSERT_EQ(full.log_lik.size(), want.size());
      // sparse_exact lists each exemplar a touched word's postings reach once, the others
      // sitting at baseline + offset.
      ASSERT_EQ(sp.form, LikelihoodOutput::Form::kSparse);
      ASSERT_EQ(sp.exemplars.size(), sp.log_lik.size());
      std::vector<uint32_t> listed = sp.exemplars;
      std::sort(listed.begin(), listed.end());
      EXPECT_EQ(std::adjacent_find(listed.begin(), listed.end()), listed.end()) << "an exemplar listed twice";
      // Listed: exemplars the corrections reach (all of them but those whose corrections sum
      // to zero, whose value is the unlisted one).
      const std::vector<uint32_t> reached = ReachedExemplars(model, obs);
      EXPECT_TRUE(std::includes(reached.begin(), reached.end(), listed.begin(), listed.end()))
          << "listed an exemplar no correction reaches";
      EXPECT_GE(listed.size() + reached.size() / 100, reached.size()) << "left out over 1% of the reached exemplars";
      if (obs.empty()) {
        EXPECT_TRUE(sp.exemplars.empty());
      }
      const std::vector<double> spd = sp.Dense(), sbd = sb.Dense(), vbd = vb.Dense();
      ASSERT_EQ(spd.size(), want.size());
      ASSERT_EQ(sbd.size(), want.size());
      EXPECT_EQ(full.terms_evaluated, uint64_t{c.words} * c.exemplars);
      for (size_t e = 0; e < want.size(); ++e) {
        ASSERT_TRUE(std::isfinite(want[e]));
        EXPECT_LE(RelErr(full.log_lik[e], want[e]), 1e-5) << "simd_full e=" << e;
        EXPECT_LE(RelErr(spd[e], want[e]), 1e-5) << "sparse_exact e=" << e;
        // Same survivors, bit-identical running totals.
        EXPECT_EQ(sbd[e], vbd[e]) << "bail-out kernels differ at e=" << e;
        if (std::isfinite(sbd[e])) {
          EXPECT_LE(RelErr(sbd[e], want[e]), 1e-5) << e;
        }
      }
      EXPECT_TRUE(std::isfinite(sbd[best])) << "the best exemplar " << best << " was discarded";
      EXPECT_EQ(sb.terms_evaluated, vb.terms_evaluated);
      EXPECT_LE(sb.terms_evaluated, uint64_t{c.words} * c.exemplars);
    }
  }
}

TEST_P(LikelihoodKernelTest, BailoutKernelsAgreeUnderEveryOptionAndInBatches) {
  const RandomModelOptions o = ModelOptions(700, 90, 7);
  const ExemplarModel model = RandomExemplarModel(o);
  std::vector<std::vector<uint32_t>> obs;
  for (uint64_t k = 0; k < 70; ++k) obs.push_back(RandomObservation(model, o, k));
  std::vector<std::span<const uint32_t>> spans(obs.begin(), obs.end());
  for (BailoutOptions bo : {BailoutOptions{}, BailoutOptions{1e-3, false, 8, 0.0},
                            BailoutOptions{1e-6, true, 64, 0.0}, BailoutOptions{1e-6, false, 32, 5.0},
                            BailoutOptions{1e-6, false, 32, 0.0, 0.0}}) {
    SCOPED_TRACE(testing::Message() << "eps=" << bo.epsilon << " hoeffding=" << bo.hoeffding
                                    << " block=" << bo.block_words << " margin=" << bo.margin_nats
                                    << " tolerance=" << bo.posterior_tolerance);
    auto scalar_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kScalarBailout, model, bo);
    auto simd_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kSimdBailout, model, bo);
    std::vector<LikelihoodOutput> batch(obs.size());
    simd_bail->EvaluateBatch(spans, batch);
    uint64_t terms = 0;
    for (size_t k = 0; k < obs.size(); ++k) {
      LikelihoodOutput sb;
      scalar_bail->Evaluate(obs[k], &sb);
      const std::vector<double> sbd = sb.Dense();
      ASSERT_EQ(sbd, batch[k].Dense()) << "patch " << k;
      EXPECT_EQ(sb.terms_evaluated, batch[k].terms_evaluated);
      std::vector<double> want(model.exemplars.num_exemplars());
      ExemplarLogLikelihoodsRef(model, obs[k], want.data());
      const size_t best = std::max_element(want.begin(), want.end()) - want.begin();
      EXPECT_TRUE(std::isfinite(sbd[best])) << "patch " << k;
      terms += sb.terms_evaluated;
    }
    // The bail-out must actually bite on these clustered models (else the test proves little).
    EXPECT_LT(terms, obs.size() * uint64_t{o.num_words} * o.num_exemplars / 2);
  }
}

// When the touched words fit one block there is no test (nothing would remain to be saved):
// the bail-outs then return every exemplar's exact log-likelihood, K_e plus the corrections.
TEST_P(LikelihoodKernelTest, OneBlockBailoutDiscardsNothing) {
  const RandomModelOptions o = ModelOptions(500, 77, 5);
  const ExemplarModel model = RandomExemplarModel(o);
  BailoutOptions bo;
  bo.block_words = 1u << 20;
  auto scalar_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kScalarBailout, model, bo);
  auto simd_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kSimdBailout, model, bo);
  for (uint64_t k = 0; k < 10; ++k) {
    const auto obs = RandomObservation(model, o, k);
    std::vector<double> want(o.num_exemplars);
    ExemplarLogLikelihoodsRef(model, obs, want.data());
    LikelihoodOutput sb, vb;
    scalar_bail->Evaluate(obs, &sb);
    simd_bail->Evaluate(obs, &vb);
    EXPECT_EQ(sb.form, LikelihoodOutput::Form::kDense);
    ASSERT_EQ(sb.log_lik, vb.Dense());
    for (size_t e = 0; e < want.size(); ++e) EXPECT_LE(RelErr(sb.log_lik[e], want[e]), 1e-5) << e;
  }
}

// A model like the KITTI-trained one, whose word differences are systematic rather than
// independent: clusters of 20 near-identical exemplars of 2 to 250 words, and each patch a
// small subset (10%) of one exemplar's words, so an exemplar pays for every word it has that
// the patch lacks. With the paper's literal order (the untouched words evaluated at run time,
// under a bound that treats their differences as independent) the bail-out discarded the
// eventual best in 50 of these 200 patches; with them summed exactly it must never.
TEST_P(LikelihoodKernelTest, BailoutKeepsTheBestOnCorrelatedWords) {
  RandomModelOptions o = ModelOptions(1000, 300, 2);
  o.cluster_size = 20;
  o.min_words = 2;
  o.max_words = 250;
  const ExemplarModel model = RandomExemplarModel(o);
  const auto& classes = model.exemplars.exemplar_class;
  const uint32_t num_classes = *std::max_element(classes.begin(), classes.end()) + 1u;
  // The paper's test alone, and with the class-aware margin (whose posterior bound is checked).
  for (double tolerance : {0.0, 1e-2}) {
    BailoutOptions bo;
    bo.posterior_tolerance = tolerance;
    auto scalar_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kScalarBailout, model, bo);
    auto simd_bail = MakeLikelihoodEvaluator(LikelihoodKernel::kSimdBailout, model, bo);
    std::mt19937_64 rng(3);
    const size_t E = model.exemplars.num_exemplars();
    size_t discarded = 0;
    for (int k = 0; k < 200; ++k) {
      const size_t base = rng() % E;
      std::vector<uint32_t> obs;
      for (uint32_t q = 0; q < o.num_words; ++q) {
        if (model.exemplars.level(base, q) == 1 && rng() % 100 < 10) obs.push_back(q);
      }
      std::vector<double> want(E);
      ExemplarLogLikelihoodsRef(model, obs, want.data());
      const size_t best = std::max_element(want.begin(), want.end()) - want.begin();
      LikelihoodOutput sb, vb;
      scalar_bail->Evaluate(obs, &sb);
      simd_bail->Evaluate(obs, &vb);
      const std::vector<double> sbd = sb.Dense();
      ASSERT_EQ(sbd, vb.Dense()) << "patch " << k;
      EXPECT_TRUE(std::isfinite(sbd[best])) << "patch " << k << " |z|=" << obs.size()
                                            << ": the best exemplar " << best << " was discarded";
      discarded += std::count_if(sbd.begin(), sbd.end(), [](double v) { return std::isinf(v); });
      if (tolerance > 0) {
        const auto got = ClassPosterior(classes, num_classes, sbd);
        const auto ref = ClassPosterior(classes, num_classes, want);
        for (uint32_t c = 0; c < num_classes; ++c) EXPECT_LE(std::abs(got[c] - ref[c]), tolerance) << k;
      }
    }
    EXPECT_GT(discarded, 0u) << "the bail-out never bit: the test proves little";
  }
}

TEST(LikelihoodEvaluatorTest, NamesRoundTrip) {
  for (LikelihoodKernel k : AllLikelihoodKernels()) {
    EXPECT_EQ(ParseLikelihoodKernel(LikelihoodKernelName(k)), k);
  }
  EXPECT_EQ(ParseLikelihoodKernel("simd_fast"), std::nullopt);
  EXPECT_EQ(AllLikelihoodKernels().size(), 5u);
}

}  // namespace
}  // namespace ul::kernels

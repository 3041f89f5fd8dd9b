// tests/engine/learn/classifier_test.cc
// Posterior by eqs. (1) and (4): against a hand computation in plain probabilities; sums to 1;
// FP = 0 gives finite scores; bail-out -inf entries drop out; an online exemplar append shifts
// the posterior towards its class. Hand values agree to 1e-12 (a few exp/log in double). The
// SIMD posterior against the scalar log-sum-exp reference on random inputs, on every target:
// both round peak/log/exp in double (the reference's peak + log(sum) to ~|peak| * eps, the SIMD
// exps to 1 ulp), so they agree to 1e-12 relative for log-likelihoods down to ~-5000.
#include "engine/learn/classifier.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "engine/learn/chow_liu.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/synthetic_data.h"
#include "hwy/tests/hwy_gtest.h"
#include "kernels/random_model.h"

namespace ul::learn {
namespace {

// A random model of `words` words and `exemplars` exemplars in `classes` classes.
kernels::RandomModelOptions ModelOptions(uint32_t words, uint32_t exemplars, uint32_t classes, uint64_t seed) {
  kernels::RandomModelOptions o;
  o.num_words = words;
  o.num_exemplars = exemplars;
  o.num_classes = classes;
  o.seed = seed;
  return o;
}

// A classifier of `model` with `kernel`.
Result<ExemplarClassifier> ClassifierWithKernel(const kernels::ExemplarModel& model, const std::vector<double>& priors,
                                                kernels::LikelihoodKernel kernel) {
  ClassifierConfig config;
  config.kernel = kernel;
  return ExemplarClassifier::Create(model, priors, config);
}

TEST(PosteriorTest, MatchesHandComputation) {
  const std::vector<double> ll = {-3.0, -5.0, -4.0, -200.0};
  const std::vector<uint16_t> cls = {0, 0, 1, 2};
  const std::vector<double> priors = {0.5, 0.3, 0.2};
  const auto post = PosteriorFromLogLikelihoods(ll, cls, priors);
  const double s0 = 0.5 * (std::exp(-3.0) + std::exp(-5.0)) / 2.0;
  const double s1 = 0.3 * std::exp(-4.0);
  const double s2 = 0.2 * std::exp(-200.0);
  const double z = s0 + s1 + s2;
  EXPECT_NEAR(post[0], s0 / z, 1e-12);
  EXPECT_NEAR(post[1], s1 / z, 1e-12);
  EXPECT_NEAR(post[2], s2 / z, 1e-12);
}

TEST(PosteriorTest, LargeNegativeScoresAndDiscardedExemplars) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  // exp(-5000) underflows: log-sum-exp must still give the exact ratio.
  const std::vector<double> ll = {-5000.0, kNegInf, -5001.0, kNegInf};
  const std::vector<uint16_t> cls = {0, 0, 1, 2};
  const auto post = PosteriorFromLogLikelihoods(ll, cls, std::vector<double>{1.0, 1.0, 1.0});
  // Class 0 averages over its 2 exemplars (one discarded counts in n_k but adds nothing).
  const double r = (0.5) / (0.5 + std::exp(-1.0));
  EXPECT_NEAR(post[0], r, 1e-12);
  EXPECT_NEAR(post[1], 1.0 - r, 1e-12);
  EXPECT_EQ(post[2], 0.0);
}

class PosteriorTargetTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(PosteriorTargetTest);

TEST_P(PosteriorTargetTest, MatchesScalarReferenceOnRandomInputs) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  std::mt19937 rng(17);
  size_t small_classes = 0;  // classes far enough below the best to take the per-class path
  for (int round = 0; round < 200; ++round) {
    const size_t E = std::vector<size_t>{1, 2, 7, 100, 1000, 4691}[round % 6];
    const size_t K = std::vector<size_t>{1, 2, 3, 5, 9}[(round / 6) % 5];
    // Centres like KITTI's (hundreds of nats below 0) or far lower; spreads from tight to wide.
    const double centre = -std::uniform_real_distribution<double>(0.0, 5000.0)(rng);
    const double spread = std::vector<double>{0.5, 5.0, 60.0, 700.0}[round % 4];
    std::normal_distribution<double> value(centre, spread);
    std::vector<double> ll(E), priors(K);
    std::vector<uint16_t> cls(E);
    for (size_t i = 0; i < E; ++i) {
      cls[i] = static_cast<uint16_t>(rng() % K);
      ll[i] = rng() % 23 == 0 ? kNegInf : value(rng);
    }
    // Per-class offsets: some classes trail the best by hundreds of nats.
    std::vector<double> offset(K);
    for (double& o : offset) o = rng() % 3 == 0 ? -std::uniform_real_distribution<double>(0.0, 1500.0)(rng) : 0.0;
    for (size_t i = 0; i < E; ++i) ll[i] += offset[cls[i]];
    for (double& p : priors) p = rng() % 7 == 0 ? 0.0 : std::uniform_real_distribution<double>(0.01, 1.0)(rng);
    const auto want = PosteriorFromLogLikelihoodsRef(ll, cls, priors);
    const auto got = PosteriorFromLogLikelihoods(ll, cls, priors);
    ASSERT_EQ(got.size(), K);
    double total = 0.0;
    for (size_t k = 0; k < K; ++k) {
      SCOPED_TRACE(testing::Message() << "round=" << round << " E=" << E << " K=" << K << " k=" << k);
      EXPECT_NEAR(got[k], want[k], 1e-12 * want[k] + 1e-300);
      total += got[k];
      small_classes += want[k] > 0.0 && want[k] < 1e-150;
    }
    if (total > 0.0) {
      EXPECT_NEAR(total, 1.0, 1e-14);
    }
  }
  EXPECT_GT(small_classes, 0u);  // the per-class path ran
}

kernels::ExemplarModel SmallModel(float fp, uint64_t seed) {
  const Observations obs = TopicObservations(300, 60, 4, 8, seed);
  kernels::ExemplarModel m;
  m.tree = *LearnChowLiuTree(obs, {});
  m.sensor.false_positive = fp;
  m.exemplars = MakeExemplarSet(m.tree, m.sensor);
  for (size_t r = 0; r < 30; ++r) {
    EXPECT_TRUE(AppendExemplar(&m.exemplars, obs.row(r), static_cast<uint16_t>(r % 3), 3).ok());
  }
  return m;
}

TEST(ExemplarClassifierTest, PosteriorsSumToOneIncludingFpZero) {
  for (float fp : {0.0f, 0.01f}) {
    auto c = ExemplarClassifier::Create(SmallModel(fp, 3), {0.2, 0.3, 0.5}, {});
    ASSERT_TRUE(c.ok()) << c.status().message();
    const Observations probe = TopicObservations(40, 60, 4, 8, 99);
    for (size_t r = 0; r < probe.size(); ++r) {
      auto post = c->Posterior(probe.row(r));
      ASSERT_TRUE(post.ok());
      double total = 0.0;
      for (double p : *post) {
        ASSERT_TRUE(std::isfinite(p));
        EXPECT_GE(p, 0.0);
        total += p;
      }
      EXPECT_NEAR(total, 1.0, 1e-12) << "fp=" << fp;
    }
  }
}

TEST(ExemplarClassifierTest, OnlineExemplarAppendFavoursItsClass) {
  auto c = ExemplarClassifier::Create(SmallModel(0.0f, 5), {1.0 / 3, 1.0 / 3, 1.0 / 3}, {});
  ASSERT_TRUE(c.ok());
  const std::vector<uint32_t> z = {1, 7, 19, 33, 50};
  const auto before = *c->Posterior(z);
  ASSERT_TRUE(c->AddExemplar(z, 2).ok());
  const auto after = *c->Posterior(z);
  EXPECT_GT(after[2], before[2]);
  EXPECT_EQ(c->model().exemplars.num_exemplars(), 31u);
  EXPECT_EQ(ExemplarWords(c->model().exemplars, 30), z);
  EXPECT_FALSE(c->AddExemplar(z, 3).ok());                          // no such class
  EXPECT_FALSE(c->AddExemplar(std::vector<uint32_t>{60}, 0).ok());  // no such word
}

// Every kernel through the classifier (each output form: dense, survivors, sparse, and the
// sparse-form class sums of kernels/class_log_sums.h) against the scalar reference posterior of
// the reference log-likelihoods, with unequal priors and a class without exemplars, before and
// after an online append (which rebuilds the evaluator and its class sums). Many exemplars
// of few words each, so sparse_exact's postings reach a small share of them, as on KITTI.
TEST(ExemplarClassifierTest, EveryKernelMatchesReferencePosterior) {
  kernels::RandomModelOptions o = ModelOptions(900, 400, 4, 21);
  o.min_words = 3;
  o.max_words = 12;
  const kernels::ExemplarModel model = kernels::RandomExemplarModel(o);
  const std::vector<double> priors = {0.1, 0.4, 0.2, 0.25, 0.05};  // class 4: no exemplars
  double listed_share = 0.0;  // sparse_exact: the largest share of exemplars it listed
  for (kernels::LikelihoodKernel kernel : kernels::AllLikelihoodKernels()) {
    SCOPED_TRACE(kernels::LikelihoodKernelName(kernel));
    auto c = ClassifierWithKernel(model, priors, kernel);
    ASSERT_TRUE(c.ok()) << c.status().message();
    for (int round = 0; round < 2; ++round) {
      for (uint64_t r = 0; r < 40; ++r) {
        const std::vector<uint32_t> z = kernels::RandomObservation(model, o, r);
        std::vector<double> ll(c->model().exemplars.num_exemplars());
        kernels::ExemplarLogLikelihoodsRef(c->model(), z, ll.data());
        const auto want = PosteriorFromLogLikelihoodsRef(ll, c->model().exemplars.exemplar_class, priors);
        const auto got = c->Posterior(z);
        ASSERT_TRUE(got.ok());
        const bool exact = kernel == kernels::LikelihoodKernel::kScalarFull ||
                           kernel == kernels::LikelihoodKernel::kSparseExact;
        for (size_t k = 0; k < priors.size(); ++k) {
          // Exact kernels: double sums, ~1e-12. The float kernels: 1e-5 relative in
          // log-likelihoods of a few hundred nats, ~1e-3 nats, so a posterior moves by ~1e-3.
          // The bail-outs: also their discards, bounded by the posterior tolerance 1e-2 for
          // uniform priors or priors proportional to class sizes (kernels/bailout_bounds.h);
          // these priors are neither, so 1e-2 here is an observed, not a proven, margin.
          EXPECT_NEAR((*got)[k], want[k], exact ? 1e-9 : 1e-2) << "patch " << r << " class " << k;
        }
        if (kernel == kernels::LikelihoodKernel::kSparseExact) {
          kernels::LikelihoodOutput out;
          kernels::MakeLikelihoodEvaluator(kernel, c->model())->Evaluate(z, &out);
          listed_share = std::max(listed_share, double(out.exemplars.size()) / out.num_exemplars);
        }
      }
      ASSERT_TRUE(c->AddExemplar(kernels::RandomObservation(model, o, 1000 + round), 1).ok());
    }
  }
  // Some exemplars listed, most not: both parts of the sparse-form sums are exercised.
  EXPECT_GT(listed_share, 0.0);
  EXPECT_LT(listed_share, 0.5);
}

// Passes of several patches (EvaluateBatch) give every kernel's posteriors to the bit, over more
// patches than one pass takes and with an empty observation among them.
TEST(ExemplarClassifierTest, PosteriorsIntoEqualsOnePatchAtATime) {
  const kernels::RandomModelOptions o = ModelOptions(700, 150, 3, 5);
  const kernels::ExemplarModel model = kernels::RandomExemplarModel(o);
  const std::vector<double> priors = {0.5, 0.3, 0.2};
  std::vector<std::vector<uint32_t>> bags;
  for (uint64_t r = 0; r < 37; ++r) bags.push_back(kernels::RandomObservation(model, o, r));
  bags[20].clear();
  const std::vector<std::span<const uint32_t>> spans(bags.begin(), bags.end());
  for (kernels::LikelihoodKernel kernel : kernels::AllLikelihoodKernels()) {
    SCOPED_TRACE(kernels::LikelihoodKernelName(kernel));
    auto c = ClassifierWithKernel(model, priors, kernel);
    ASSERT_TRUE(c.ok()) << c.status().message();
    std::vector<double> batched(bags.size() * priors.size(), -1.0);
    ASSERT_TRUE(c->PosteriorsInto(spans, batched).ok());
    for (size_t p = 0; p < bags.size(); ++p) {
      std::vector<double> one(priors.size());
      ASSERT_TRUE(c->PosteriorInto(bags[p], one).ok());
      for (size_t k = 0; k < priors.size(); ++k) EXPECT_EQ(batched[p * priors.size() + k], one[k]) << p << " " << k;
    }
    // An unsorted observation or the wrong room: an error, and nothing written.
    std::vector<std::vector<uint32_t>> bad = {bags[0], {5, 3}};
    const std::vector<std::span<const uint32_t>> bad_spans(bad.begin(), bad.end());
    std::vector<double> untouched(2 * priors.size(), -1.0);
    const Status bad_status = c->PosteriorsInto(bad_spans, untouched);
    EXPECT_FALSE(bad_status.ok());
    EXPECT_NE(bad_status.message().find("(observation 1 of 2)"), std::string::npos) << bad_status.message();
    EXPECT_EQ(untouched, std::vector<double>(2 * priors.size(), -1.0));
    std::vector<double> short_room(priors.size());
    EXPECT_FALSE(c->PosteriorsInto(spans, short_room).ok());
  }
}

TEST(ExemplarClassifierTest, RejectsBadInput) {
  EXPECT_FALSE(ExemplarClassifier::Create(SmallModel(0.0f, 1), {0.5, 0.5}, {}).ok());  // class 2 has no prior
  EXPECT_FALSE(ExemplarClassifier::Create(SmallModel(0.0f, 1), {0.0, 0.0, 0.0}, {}).ok());
  auto c = ExemplarClassifier::Create(SmallModel(0.0f, 1), {0.2, 0.3, 0.5}, {});
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(c->Posterior(std::vector<uint32_t>{5, 3}).ok());   // unsorted
  EXPECT_FALSE(c->Posterior(std::vector<uint32_t>{600}).ok());    // out of range
}

}  // namespace
}  // namespace ul::learn

// ClassLogSums against a long-double log-sum-exp over the output expanded to E entries, for
// all three output forms, on random outputs and on the cases its fallbacks exist for: a listed
// exemplar holding almost all of its class's baseline mass (the subtraction S_k - W_k would
// cancel), a class far below the others (own-peak sums), classes without exemplars or without
// survivors. The listed forms' sums run through the SIMD kernels of kernels/class_posterior.h,
// so the random cases run again on every compiled Highway target.
#include "kernels/class_log_sums.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "hwy/tests/hwy_gtest.h"
#include "kernels/class_posterior.h"

namespace ul::kernels {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

// ln sum_{i in class k} exp(dense[i]) in long double about the class's own maximum.
std::vector<double> ReferenceLogSums(const std::vector<double>& dense, const std::vector<uint16_t>& cls,
                                     size_t K) {
  std::vector<double> peak(K, kNegInf), out(K, kNegInf);
  for (size_t i = 0; i < dense.size(); ++i) peak[cls[i]] = std::max(peak[cls[i]], dense[i]);
  std::vector<long double> sum(K, 0.0L);
  for (size_t i = 0; i < dense.size(); ++i) {
    if (dense[i] != kNegInf) sum[cls[i]] += std::exp(static_cast<long double>(dense[i]) - peak[cls[i]]);
  }
  for (size_t k = 0; k < K; ++k) {
    if (peak[k] != kNegInf) out[k] = static_cast<double>(peak[k] + std::log(sum[k]));
  }
  return out;
}

// Posterior() against the reference's log-sums through PosteriorFromClassLogSums: priors from
// `rng` (one class in five at 0), class sizes from `cls`.
void ExpectPosteriorMatchesReference(const ClassLogSums& sums, const LikelihoodOutput& out,
                                     const std::vector<uint16_t>& cls, size_t K, std::mt19937_64& rng) {
  std::vector<double> priors(K);
  for (double& p : priors) p = rng() % 5 == 0 ? 0.0 : std::uniform_real_distribution<double>(0.01, 1.0)(rng);
  std::vector<uint32_t> members(K, 0);
  for (uint16_t c : cls) ++members[c];
  std::vector<double> want = ReferenceLogSums(out.Dense(), cls, K), got(K);
  PosteriorFromClassLogSums(priors, members, want);
  sums.Posterior(out, priors, members, got);
  for (size_t k = 0; k < K; ++k) EXPECT_NEAR(got[k], want[k], 1e-9 * want[k] + 1e-300) << "class " << k;
}

void ExpectMatchesReference(const ClassLogSums& sums, const LikelihoodOutput& out, const std::vector<uint16_t>& cls,
                            size_t K, double tolerance = 1e-9) {
  std::vector<double> got(K);
  const double shift = sums.Compute(out, got);
  ASSERT_TRUE(std::isfinite(shift));
  const std::vector<double> want = ReferenceLogSums(out.Dense(), cls, K);
  for (size_t k = 0; k < K; ++k) {
    if (want[k] == kNegInf) {
      EXPECT_EQ(got[k], kNegInf) << "class " << k;
    } else {
      EXPECT_NEAR(got[k] + shift, want[k], tolerance * std::max(1.0, std::abs(want[k]))) << "class " << k;
    }
  }
}

struct Model {
  std::vector<uint16_t> cls;
  std::vector<double> baseline;
};

Model RandomModel(std::mt19937_64& rng, size_t E, size_t K_used) {
  Model m;
  std::uniform_real_distribution<double> b(-300.0, -50.0);
  for (size_t i = 0; i < E; ++i) {
    m.cls.push_back(static_cast<uint16_t>(rng() % K_used));
    m.baseline.push_back(b(rng));
  }
  return m;
}

// A kSparse output listing a random share of the exemplars with random corrections.
LikelihoodOutput RandomSparse(std::mt19937_64& rng, const Model& m, double share, double spread) {
  LikelihoodOutput out;
  out.form = LikelihoodOutput::Form::kSparse;
  out.num_exemplars = static_cast<uint32_t>(m.cls.size());
  out.baseline = m.baseline;
  out.offset = std::uniform_real_distribution<double>(-500.0, 100.0)(rng);
  std::normal_distribution<double> delta(0.0, spread);
  std::vector<uint32_t> order(m.cls.size());
  std::iota(order.begin(), order.end(), 0u);
  std::shuffle(order.begin(), order.end(), rng);
  order.resize(static_cast<size_t>(share * order.size()));
  for (uint32_t e : order) {
    out.exemplars.push_back(e);
    out.log_lik.push_back(m.baseline[e] + out.offset + delta(rng));
  }
  return out;
}

void SparseOutputsMatchReference() {
  std::mt19937_64 rng(11);
  for (size_t E : {1, 2, 7, 64, 300, 1000}) {
    for (size_t K : {1, 3, 7}) {
      const Model m = RandomModel(rng, E, K);
      const ClassLogSums sums(m.cls, K + 1, m.baseline);  // one class without exemplars
      for (double share : {0.0, 0.05, 0.5, 1.0}) {
        for (double spread : {0.1, 5.0, 60.0}) {
          SCOPED_TRACE(testing::Message() << "E=" << E << " K=" << K << " share=" << share << " spread=" << spread);
          const LikelihoodOutput out = RandomSparse(rng, m, share, spread);
          ExpectMatchesReference(sums, out, m.cls, K + 1);
          ExpectPosteriorMatchesReference(sums, out, m.cls, K + 1, rng);
        }
      }
    }
  }
}

TEST(ClassLogSumsTest, SparseOutputsMatchReference) { SparseOutputsMatchReference(); }

// Class 0: one exemplar at baseline 0 holds all but ~e^-40 of the class's baseline mass; listing
// it with a large negative correction leaves S_0 - W_0 to cancellation, so the unlisted mass
// must be summed directly. Class 1 sits 1,000 nats below: its sum about the overall maximum
// underflows and is taken about its own peak.
void CancellationAndFarBelowClasses() {
  Model m;
  m.cls = {0, 0, 0, 0, 1, 1, 2};
  m.baseline = {0.0, -40.0, -41.0, -45.0, -1000.0, -1003.0, -5.0};
  const ClassLogSums sums(m.cls, 3, m.baseline);
  for (double delta : {-1.0, -30.0, -80.0, -700.0, 3.0}) {
    SCOPED_TRACE(testing::Message() << "delta=" << delta);
    LikelihoodOutput out;
    out.form = LikelihoodOutput::Form::kSparse;
    out.num_exemplars = 7;
    out.baseline = m.baseline;
    out.offset = -123.5;
    out.exemplars = {0, 4};
    out.log_lik = {m.baseline[0] + out.offset + delta, m.baseline[4] + out.offset + 2.0};
    ExpectMatchesReference(sums, out, m.cls, 3, 1e-12);
    std::mt19937_64 rng(3);
    ExpectPosteriorMatchesReference(sums, out, m.cls, 3, rng);
    // The same with every exemplar listed (nothing unlisted in any class).
    out.exemplars = {0, 1, 2, 3, 4, 5, 6};
    out.log_lik.clear();
    for (uint32_t e : out.exemplars) out.log_lik.push_back(m.baseline[e] + out.offset + (e == 0 ? delta : 0.5));
    ExpectMatchesReference(sums, out, m.cls, 3, 1e-12);
  }
}

TEST(ClassLogSumsTest, CancellationAndFarBelowClasses) { CancellationAndFarBelowClasses(); }

void DenseAndSurvivorOutputs() {
  std::mt19937_64 rng(5);
  const Model m = RandomModel(rng, 500, 4);
  const ClassLogSums sums(m.cls, 5, {});
  std::uniform_real_distribution<double> ll(-900.0, -100.0);
  LikelihoodOutput dense;
  dense.SetDense(500);
  for (double& v : dense.log_lik) v = rng() % 4 == 0 ? kNegInf : ll(rng);
  dense.log_lik[17] = -2000.0;  // a lone far-below survivor
  ExpectMatchesReference(sums, dense, m.cls, 5);
  ExpectPosteriorMatchesReference(sums, dense, m.cls, 5, rng);
  LikelihoodOutput survivors;
  survivors.form = LikelihoodOutput::Form::kSurvivors;
  survivors.num_exemplars = 500;
  for (uint32_t e = 0; e < 500; e += 7) {
    if (m.cls[e] == 2) continue;  // class 2 keeps no survivor
    survivors.exemplars.push_back(e);
    survivors.log_lik.push_back(ll(rng));
  }
  ExpectMatchesReference(sums, survivors, m.cls, 5);
  ExpectPosteriorMatchesReference(sums, survivors, m.cls, 5, rng);
  // Everything discarded: no class has a finite sum.
  LikelihoodOutput none;
  none.form = LikelihoodOutput::Form::kSurvivors;
  none.num_exemplars = 500;
  std::vector<double> got(5);
  sums.Compute(none, got);
  for (double g : got) EXPECT_EQ(g, kNegInf);
}

TEST(ClassLogSumsTest, DenseAndSurvivorOutputs) { DenseAndSurvivorOutputs(); }

// Random survivor lists of every length from 0 to 40 (all tails of the vector widths), classes
// up to 9 (two groups of class accumulators), some classes without survivors.
void RandomSurvivorOutputs() {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> ll(-900.0, -100.0);
  for (size_t K : {1, 5, 9}) {
    const Model m = RandomModel(rng, 60, K);
    const ClassLogSums sums(m.cls, K, {});
    for (size_t n = 0; n <= 40; ++n) {
      SCOPED_TRACE(testing::Message() << "K=" << K << " n=" << n);
      LikelihoodOutput out;
      out.form = LikelihoodOutput::Form::kSurvivors;
      out.num_exemplars = 60;
      std::vector<uint32_t> order(60);
      std::iota(order.begin(), order.end(), 0u);
      std::shuffle(order.begin(), order.end(), rng);
      for (size_t j = 0; j < n; ++j) {
        out.exemplars.push_back(order[j]);
        out.log_lik.push_back(rng() % 9 == 0 ? kNegInf : ll(rng));
      }
      if (MaxOfDoublesRef(out.log_lik.data(), n) == kNegInf) continue;  // checked in DenseAndSurvivorOutputs
      ExpectMatchesReference(sums, out, m.cls, K);
    }
  }
}

TEST(ClassLogSumsTest, RandomSurvivorOutputs) { RandomSurvivorOutputs(); }

// Dense and survivor outputs of the cases the own-peak passes and the sampled shift exist for,
// every length from 1 to 40 and some long ones (vector tails), on random classes: classes
// thousands of nats below the best (summed about their own peaks, by SIMD passes), a class all
// -infinity or without survivors, one without exemplars, and the first 16 values (the shift's
// sample) at the top, within the 300-nat slack below it, or far below it (the pass again about
// the maximum), or all -infinity. Compute(), Posterior() and DenseClassLogSums() (with and
// without the class sizes) against the long-double reference.
void FarBelowClassesAndSampledShifts() {
  std::mt19937_64 rng(29);
  std::vector<size_t> lengths(40);
  std::iota(lengths.begin(), lengths.end(), size_t{1});
  for (size_t n : {63, 64, 65, 1000, 4693}) lengths.push_back(n);
  for (size_t K : {1, 3, 6, 9}) {
    for (size_t E : lengths) {
      const Model m = RandomModel(rng, E, K);  // class K: no exemplars
      const ClassLogSums sums(m.cls, K + 1, {});
      std::vector<uint32_t> members(K + 1, 0);
      for (uint16_t c : m.cls) ++members[c];
      std::vector<double> level(K);
      for (double& l : level) l = rng() % 3 == 0 ? -std::uniform_real_distribution<double>(600.0, 4000.0)(rng) : 0.0;
      const size_t discarded = rng() % 2 == 0 ? rng() % K : K;  // a class all -infinity
      const int sample = static_cast<int>(rng() % 4);  // first 16: as the rest, -200, -1500 or -infinity
      std::normal_distribution<double> spread(-300.0, 40.0);
      LikelihoodOutput dense;
      dense.SetDense(static_cast<uint32_t>(E));
      for (size_t i = 0; i < E; ++i) {
        double& v = dense.log_lik[i];
        v = m.cls[i] == discarded || rng() % 13 == 0 ? kNegInf : level[m.cls[i]] + spread(rng);
        if (i < 16 && sample > 0 && v != kNegInf) v = std::array<double, 4>{0.0, -500.0, -1800.0, kNegInf}[sample];
      }
      SCOPED_TRACE(testing::Message() << "K=" << K << " E=" << E << " sample=" << sample);
      if (MaxOfDoublesRef(dense.log_lik.data(), E) == kNegInf) continue;  // checked in DenseAndSurvivorOutputs
      ExpectMatchesReference(sums, dense, m.cls, K + 1);
      ExpectPosteriorMatchesReference(sums, dense, m.cls, K + 1, rng);
      const std::vector<double> want = ReferenceLogSums(dense.log_lik, m.cls, K + 1);
      for (bool sizes : {false, true}) {
        std::vector<double> got(K + 1);
        const double shift = DenseClassLogSums(dense.log_lik, m.cls, got, sizes ? std::span<const uint32_t>(members)
                                                                                : std::span<const uint32_t>());
        for (size_t k = 0; k <= K; ++k) {
          if (want[k] == kNegInf) {
            EXPECT_EQ(got[k], kNegInf) << "class " << k;
          } else {
            EXPECT_NEAR(got[k] + shift, want[k], 1e-9 * std::max(1.0, std::abs(want[k]))) << "class " << k;
          }
        }
      }
      // The same values as survivors: every other exemplar (and all of one class) discarded.
      LikelihoodOutput survivors;
      survivors.form = LikelihoodOutput::Form::kSurvivors;
      survivors.num_exemplars = static_cast<uint32_t>(E);
      for (uint32_t e = 0; e < E; ++e) {
        if (dense.log_lik[e] == kNegInf || (e % 2 == 1 && rng() % 2 == 0)) continue;
        survivors.exemplars.push_back(e);
        survivors.log_lik.push_back(dense.log_lik[e]);
      }
      if (survivors.exemplars.empty()) continue;
      ExpectMatchesReference(sums, survivors, m.cls, K + 1);
      ExpectPosteriorMatchesReference(sums, survivors, m.cls, K + 1, rng);
    }
  }
}

TEST(ClassLogSumsTest, FarBelowClassesAndSampledShifts) { FarBelowClassesAndSampledShifts(); }

// PosteriorFromClassLogSums against the plain formula in long double: random log-sums (some
// -infinity, some far apart), priors (some 0) and class sizes (some 0).
void PosteriorMatchesReference() {
  std::mt19937_64 rng(23);
  for (size_t K : {1, 2, 5, 7, 8, 9, 17}) {
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<double> log_sums(K), priors(K);
      std::vector<uint32_t> members(K);
      for (size_t k = 0; k < K; ++k) {
        log_sums[k] = rng() % 7 == 0 ? kNegInf : std::uniform_real_distribution<double>(-800.0, 50.0)(rng);
        priors[k] = rng() % 9 == 0 ? 0.0 : std::uniform_real_distribution<double>(1e-3, 1.0)(rng);
        members[k] = rng() % 11 == 0 ? 0u : static_cast<uint32_t>(1 + rng() % 5000);
      }
      std::vector<long double> score(K, -1.0L);
      long double best = -std::numeric_limits<long double>::infinity();
      for (size_t k = 0; k < K; ++k) {
        if (log_sums[k] == kNegInf || priors[k] == 0.0 || members[k] == 0) continue;
        score[k] = log_sums[k] + std::log(static_cast<long double>(priors[k]) / members[k]);
        best = std::max(best, score[k]);
      }
      std::vector<long double> want(K, 0.0L);
      long double total = 0.0L;
      for (size_t k = 0; k < K; ++k) {
        if (score[k] != -1.0L) total += want[k] = std::exp(score[k] - best);
      }
      std::vector<double> got = log_sums;
      PosteriorFromClassLogSums(priors, members, got);
      for (size_t k = 0; k < K; ++k) {
        SCOPED_TRACE(testing::Message() << "K=" << K << " trial=" << trial << " k=" << k);
        if (total == 0.0L || score[k] == -1.0L) {
          EXPECT_EQ(got[k], 0.0);
        } else {
          const double p = static_cast<double>(want[k] / total);
          EXPECT_NEAR(got[k], p, 1e-12 * p + 1e-300);
        }
      }
    }
  }
}

TEST(ClassLogSumsTest, PosteriorMatchesReference) { PosteriorMatchesReference(); }

// The same cases on every compiled Highway target (dynamic dispatch picks the one set).
class ClassLogSumsTargetTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(ClassLogSumsTargetTest);

TEST_P(ClassLogSumsTargetTest, SparseOutputsMatchReference) { SparseOutputsMatchReference(); }
TEST_P(ClassLogSumsTargetTest, CancellationAndFarBelowClasses) { CancellationAndFarBelowClasses(); }
TEST_P(ClassLogSumsTargetTest, DenseAndSurvivorOutputs) { DenseAndSurvivorOutputs(); }
TEST_P(ClassLogSumsTargetTest, RandomSurvivorOutputs) { RandomSurvivorOutputs(); }
TEST_P(ClassLogSumsTargetTest, FarBelowClassesAndSampledShifts) { FarBelowClassesAndSampledShifts(); }

TEST(ClassLogSumsTest, PosteriorFromClassLogSumsWeighsPriorsAndClassSizes) {
  // Two classes of 1 and 3 exemplars with equal log-sums: the mean likelihood (eq. 4) favours
  // the smaller class 3:1 at equal priors; class 2 has no exemplars and class 3 prior 0.
  std::vector<double> posterior = {5.0, 5.0, kNegInf, 5.0};
  const std::vector<double> priors = {1.0, 1.0, 1.0, 0.0};
  const std::vector<uint32_t> members = {1, 3, 0, 2};
  PosteriorFromClassLogSums(priors, members, posterior);
  EXPECT_NEAR(posterior[0], 0.75, 1e-15);
  EXPECT_NEAR(posterior[1], 0.25, 1e-15);
  EXPECT_EQ(posterior[2], 0.0);
  EXPECT_EQ(posterior[3], 0.0);
}

}  // namespace
}  // namespace ul::kernels

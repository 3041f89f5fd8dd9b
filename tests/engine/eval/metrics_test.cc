// tests/engine/eval/metrics_test.cc
// Precision, recall and F0.5 on confusion matrices computed by hand, both normalisations, and the
// class-prior F0.5 of Fig. 9 checked against a simulated prior-drawing classifier. Exact values
// are ratios of small integers (compared to 1e-12); the simulation's tolerance is 4 standard
// errors of a proportion over 400k draws.
#include "engine/eval/metrics.h"

#include <gtest/gtest.h>

#include <random>

namespace ul::eval {
namespace {

// Rows = predicted, columns = truth:
//            t0  t1  t2
//   p0       8   2   0
//   p1       1   5   4
//   p2       1   3   6
ConfusionMatrix HandMatrix() {
  ConfusionMatrix m(3);
  const int counts[3][3] = {{8, 2, 0}, {1, 5, 4}, {1, 3, 6}};
  for (int p = 0; p < 3; ++p) {
    for (int t = 0; t < 3; ++t) m.Add(p, t, counts[p][t]);
  }
  return m;
}

TEST(MetricsTest, F05Formula) {
  EXPECT_NEAR(F05(0.5, 0.25), 1.25 * 0.125 / (0.125 + 0.25), 1e-12);
  EXPECT_NEAR(F05(1.0, 1.0), 1.0, 1e-12);
  EXPECT_NEAR(F05(0.8, 0.4), 1.25 * 0.32 / (0.2 + 0.4), 1e-12);  // = 2/3
  EXPECT_EQ(F05(0.0, 0.0), 0.0);
  EXPECT_EQ(F05(0.7, 0.0), 0.0);
  // F0.5 weighs precision more: swapping P and R lowers it when P > R.
  EXPECT_GT(F05(0.9, 0.3), F05(0.3, 0.9));
}

TEST(MetricsTest, HandComputedConfusion) {
  const ConfusionMatrix m = HandMatrix();
  EXPECT_EQ(m.Total(), 30u);
  EXPECT_EQ(m.Support(0), 10u);
  EXPECT_EQ(m.Support(1), 10u);
  EXPECT_EQ(m.Support(2), 10u);
  EXPECT_EQ(m.Predicted(1), 10u);
  const StageScores s = ScoreConfusion(m);
  // Class 0: TP 8, predicted 10, support 10.
  EXPECT_NEAR(s.classes[0].precision, 0.8, 1e-12);
  EXPECT_NEAR(s.classes[0].recall, 0.8, 1e-12);
  EXPECT_NEAR(s.classes[0].f05, 0.8, 1e-12);
  // Class 1: TP 5, predicted 10, support 10.
  EXPECT_NEAR(s.classes[1].precision, 0.5, 1e-12);
  EXPECT_NEAR(s.classes[1].recall, 0.5, 1e-12);
  // Class 2: TP 6, predicted 10, support 10.
  EXPECT_NEAR(s.classes[2].precision, 0.6, 1e-12);
  EXPECT_EQ(s.classes_present, 3);
  ASSERT_TRUE(s.mean_f05.has_value());
  EXPECT_NEAR(*s.mean_f05, (0.8 + 0.5 + 0.6) / 3, 1e-12);
}

TEST(MetricsTest, UnbalancedAndAbsentClasses) {
  // Class 2 never occurs in the truth but is predicted once; class 1 is never predicted.
  ConfusionMatrix m(3);
  m.Add(0, 0, 6);
  m.Add(0, 1, 3);
  m.Add(2, 0, 1);
  const StageScores s = ScoreConfusion(m);
  EXPECT_NEAR(s.classes[0].precision, 6.0 / 9, 1e-12);
  EXPECT_NEAR(s.classes[0].recall, 6.0 / 7, 1e-12);
  EXPECT_NEAR(s.classes[0].f05, F05(6.0 / 9, 6.0 / 7), 1e-12);
  EXPECT_EQ(s.classes[1].precision, 0.0);  // never predicted
  EXPECT_EQ(s.classes[1].recall, 0.0);
  EXPECT_EQ(s.classes[1].support, 3u);
  EXPECT_EQ(s.classes[2].support, 0u);
  EXPECT_EQ(s.classes_present, 2);  // class 2 is absent from the truth: not in the mean
  EXPECT_NEAR(*s.mean_f05, (F05(6.0 / 9, 6.0 / 7) + 0.0) / 2, 1e-12);
  EXPECT_FALSE(ScoreConfusion(ConfusionMatrix(3)).mean_f05.has_value());
}

TEST(MetricsTest, NormalisedBothWays) {
  ConfusionMatrix m(2);
  m.Add(0, 0, 3);
  m.Add(0, 1, 1);
  m.Add(1, 1, 4);
  const auto by_row = m.RowNormalised();     // precision view
  const auto by_col = m.ColumnNormalised();  // recall view
  EXPECT_NEAR(by_row[0], 0.75, 1e-12);
  EXPECT_NEAR(by_row[1], 0.25, 1e-12);
  EXPECT_NEAR(by_row[3], 1.0, 1e-12);
  EXPECT_NEAR(by_col[0], 1.0, 1e-12);
  EXPECT_NEAR(by_col[1], 0.2, 1e-12);
  EXPECT_NEAR(by_col[3], 0.8, 1e-12);
  const StageScores s = ScoreConfusion(m);
  // The diagonals are the precision and the recall of Table 3 (Fig. 8 caption).
  EXPECT_NEAR(by_row[0], s.classes[0].precision, 1e-12);
  EXPECT_NEAR(by_col[3], s.classes[1].recall, 1e-12);
  ConfusionMatrix empty(2);
  for (double v : empty.RowNormalised()) EXPECT_EQ(v, 0.0);
}

TEST(MetricsTest, ClassPriorF05EqualsPrior) {
  ConfusionMatrix m(3);
  m.Add(0, 0, 30);
  m.Add(1, 1, 10);
  m.Add(0, 2, 60);  // predictions do not matter for the prior classifier
  const StageScores prior = ClassPriorScores(m);
  EXPECT_NEAR(prior.classes[0].f05, 0.3, 1e-12);
  EXPECT_NEAR(prior.classes[1].f05, 0.1, 1e-12);
  EXPECT_NEAR(prior.classes[2].f05, 0.6, 1e-12);
  EXPECT_NEAR(prior.classes[2].precision, 0.6, 1e-12);
  EXPECT_NEAR(*prior.mean_f05, (0.3 + 0.1 + 0.6) / 3, 1e-12);
}

TEST(MetricsTest, ClassPriorMatchesSimulatedRandomClassifier) {
  const std::vector<double> priors = {0.5, 0.3, 0.15, 0.05};
  std::mt19937_64 rng(7);
  std::discrete_distribution<int> draw(priors.begin(), priors.end());
  ConfusionMatrix truth_only(4), simulated(4);
  const int n = 400000;
  for (int i = 0; i < n; ++i) {
    const int truth = draw(rng);
    simulated.Add(draw(rng), truth);  // the label ignores the input
    truth_only.Add(truth, truth);
  }
  const StageScores expected = ClassPriorScores(truth_only);
  const StageScores got = ScoreConfusion(simulated);
  for (int k = 0; k < 4; ++k) {
    // Precision is a proportion over ~n p_k predictions: se = sqrt(p(1-p)/(n p)).
    const double p = priors[static_cast<size_t>(k)];
    const double se = std::sqrt(p * (1 - p) / (n * p));
    EXPECT_NEAR(got.classes[static_cast<size_t>(k)].f05,
                expected.classes[static_cast<size_t>(k)].f05, 4 * se)
        << "class " << k;
  }
}

}  // namespace
}  // namespace ul::eval

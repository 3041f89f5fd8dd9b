// Tests kernels/bailout_bounds against the inequalities themselves: the Bennett threshold makes
// the bound equal epsilon (to 1e-9 relative, from above), Hoeffding's matches its closed form,
// both are capped by the deterministic bound and vanish when nothing remains; the class-aware
// margin is ln(K n_max / tolerance).
#include "kernels/bailout_bounds.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace ul::kernels {
namespace {

double BennettLogBound(double delta, double var, double m) {
  const double f = std::asinh(delta * m / var);
  return (var / (m * m)) * (std::cosh(f) - 1.0) - (delta / m) * f;
}

TEST(BailoutBoundsTest, BennettThresholdSolvesTheBound) {
  for (double var : {0.01, 1.0, 13.0, 400.0}) {
    for (double m : {0.1, 1.0, 6.0}) {
      for (double eps : {1e-2, 1e-6, 1e-12}) {
        const RemainingWordStats s{var, m, 1e9, 1e9};
        const double d = CatchUpDelta(s, eps, false);
        EXPECT_NEAR(BennettLogBound(d, var, m), std::log(eps), 1e-7 * std::abs(std::log(eps)))
            << var << " " << m << " " << eps;
        EXPECT_LE(BennettLogBound(d, var, m), std::log(eps) + 1e-12);
        // Never below the Gaussian value (Bennett is weaker than a Gaussian tail).
        EXPECT_GE(d, std::sqrt(2 * var * -std::log(eps)) * (1 - 1e-12));
        EXPECT_GT(CatchUpDelta(s, eps / 10, false), d);
      }
    }
  }
}

TEST(BailoutBoundsTest, HoeffdingCapAndEmpty) {
  EXPECT_NEAR(CatchUpDelta({1.0, 1.0, 1e9, 4.0}, 1e-6, true), std::sqrt(8.0 * std::log(1e6)), 1e-12);
  EXPECT_EQ(CatchUpDelta({100.0, 2.0, 3.0, 4.0}, 1e-6, false), 3.0);  // S <= sum |X_q|
  EXPECT_EQ(CatchUpDelta({}, 1e-6, false), 0.0);
  EXPECT_EQ(CatchUpDelta({0.0, 0.0, 0.0, 0.0}, 1e-6, true), 0.0);
}

TEST(BailoutBoundsTest, ClassPosteriorMarginFromClassSizes) {
  const std::vector<uint16_t> classes = {0, 2, 2, 2, 0};  // class 1 has no exemplars
  EXPECT_NEAR(ClassPosteriorMargin(classes, 1e-2), std::log(2 * 3 / 1e-2), 1e-12);
  EXPECT_EQ(ClassPosteriorMargin(classes, 0.0), 0.0);
  EXPECT_EQ(ClassPosteriorMargin({}, 1e-2), 0.0);
  EXPECT_EQ(ClassPosteriorMargin(std::vector<uint16_t>{0}, 1.0), 0.0);  // ln(1) = 0
}

}  // namespace
}  // namespace ul::kernels

// Compares the Highway class-posterior sums with their scalar references on every compiled
// target. The maximum is exact. Each SIMD exp is within 1 ulp of std::exp and all terms are
// positive, so another summation order moves a class sum by at most (n + 2) * eps relative
// (plus flushed subnormals, n * DBL_MIN absolute).
#include "kernels/class_posterior.h"

#include <cfloat>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "hwy/tests/hwy_gtest.h"

namespace ul::kernels {
namespace {

class ClassPosteriorKernelTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(ClassPosteriorKernelTest);

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

TEST_P(ClassPosteriorKernelTest, MaxMatchesReference) {
  std::mt19937 rng(3);
  std::normal_distribution<double> value(-300.0, 100.0);
  EXPECT_EQ(MaxOfDoubles(nullptr, 0), kNegInf);
  for (size_t n : {1, 2, 3, 7, 8, 9, 15, 16, 17, 100, 4691}) {
    std::vector<double> x(n + 1);
    for (double& v : x) v = value(rng);
    x[1 + rng() % n] = kNegInf;
    // Unaligned: one double of offset.
    EXPECT_EQ(MaxOfDoubles(x.data() + 1, n), MaxOfDoublesRef(x.data() + 1, n)) << "n=" << n;
  }
}

TEST_P(ClassPosteriorKernelTest, ClassSumsMatchReference) {
  std::mt19937 rng(5);
  // Spreads from a few nats (every term counts) to ~800 (terms far below the normal range).
  for (double spread : {3.0, 50.0, 800.0}) {
    std::normal_distribution<double> value(-spread, spread);
    for (size_t classes : {1, 2, 5, 8, 9, 17}) {
      for (size_t n : {1, 3, 8, 9, 31, 64, 100, 4691}) {
        std::vector<double> ll(n + 1);
        std::vector<uint16_t> cls(n + 1);
        for (size_t i = 0; i < n + 1; ++i) {
          ll[i] = std::min(0.0, value(rng));
          cls[i] = static_cast<uint16_t>(rng() % classes);
          if (rng() % 17 == 0) ll[i] = kNegInf;  // a bail-out's discarded exemplar
        }
        const double shift = MaxOfDoublesRef(ll.data() + 1, n) + (rng() % 2 ? 0.0 : 1.5);
        if (!std::isfinite(shift)) continue;
        std::vector<double> want(classes, -1.0), got(classes, -1.0);
        ClassExpSumsRef(ll.data() + 1, cls.data() + 1, n, shift, classes, want.data());
        ClassExpSums(ll.data() + 1, cls.data() + 1, n, shift, classes, got.data());
        for (size_t k = 0; k < classes; ++k) {
          SCOPED_TRACE(testing::Message() << "spread=" << spread << " classes=" << classes << " n=" << n
                                          << " k=" << k);
          const double tol = double(n + 2) * DBL_EPSILON * want[k] + double(n) * DBL_MIN;
          EXPECT_NEAR(got[k], want[k], tol);
        }
      }
    }
  }
}

TEST_P(ClassPosteriorKernelTest, EmptyAndExactValues) {
  std::vector<double> sums(3, -1.0);
  ClassExpSums(nullptr, nullptr, 0, 0.0, 3, sums.data());
  EXPECT_EQ(sums, std::vector<double>(3, 0.0));
  // exp(0) = 1 exactly and exp(-inf) = 0 on every target: the class of the maximum sums >= 1.
  const std::vector<double> ll = {-2.0, 0.0, kNegInf, 0.0, kNegInf};
  const std::vector<uint16_t> cls = {0, 1, 2, 1, 0};
  ClassExpSums(ll.data(), cls.data(), ll.size(), 0.0, 3, sums.data());
  EXPECT_NEAR(sums[0], std::exp(-2.0), 2 * DBL_EPSILON * std::exp(-2.0));
  EXPECT_EQ(sums[1], 2.0);
  EXPECT_EQ(sums[2], 0.0);
}

}  // namespace
}  // namespace ul::kernels

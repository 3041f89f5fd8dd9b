// Compares the Highway class-posterior sums with their scalar references on every compiled
// target. The maximum is exact. Each SIMD exp is within 1 ulp of std::exp and all terms are
// positive, so another summation order moves a class sum by at most (n + 2) * eps relative
// (plus flushed subnormals, n * DBL_MIN absolute). The listed form's sums gather classes and
// weights by exemplar id and take a multiple of each weight off its exp: the same bound
// relative to the sum of the terms' magnitudes.
#include "kernels/class_posterior.h"

#include <cfloat>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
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

TEST_P(ClassPosteriorKernelTest, ListedClassSumsMatchReference) {
  std::mt19937 rng(9);
  for (double spread : {3.0, 50.0, 800.0}) {
    std::normal_distribution<double> value(-spread, spread);
    for (size_t classes : {1, 2, 5, 7, 8, 9, 17}) {
      for (size_t E : {1, 9, 300, 4693}) {
        std::vector<uint16_t> cls(E);
        std::vector<double> weight(E);
        for (size_t i = 0; i < E; ++i) {
          cls[i] = static_cast<uint16_t>(rng() % classes);
          weight[i] = std::exp(std::uniform_real_distribution<double>(-50.0, 0.0)(rng));
        }
        const std::vector<double> table = ExemplarWeightClassTable(cls, weight);
        ASSERT_EQ(table.size(), 2 * (E + 1));
        std::vector<uint32_t> order(E);
        std::iota(order.begin(), order.end(), 0u);
        for (size_t n : {size_t{0}, size_t{1}, size_t{3}, size_t{7}, size_t{8}, size_t{9}, size_t{31}, E / 3, E}) {
          if (n > E) continue;
          std::shuffle(order.begin(), order.end(), rng);
          // One entry of offset (unaligned lists), ids distinct, in no order.
          std::vector<uint32_t> ids(order.begin(), order.begin() + n);
          ids.insert(ids.begin(), 0u);
          std::vector<double> ll(n + 1);
          for (double& v : ll) v = rng() % 17 == 0 ? kNegInf : std::min(0.0, value(rng));
          const double top = MaxOfDoublesRef(ll.data() + 1, n);
          const double shift = std::isfinite(top) ? top + (rng() % 2 ? 0.0 : 1.5) : 0.0;
          // Weight scales: none (no weights read), and ones that make terms of both signs.
          for (double scale : {0.0, 1e-3, 1.0, 7.5}) {
            std::vector<double> want(classes, -1.0), got(classes, -1.0), magnitude(classes, 0.0);
            ListedClassExpSumsRef(ll.data() + 1, ids.data() + 1, n, table, shift, scale, classes, want.data());
            ListedClassExpSums(ll.data() + 1, ids.data() + 1, n, table, shift, scale, classes, got.data());
            for (size_t j = 1; j <= n; ++j) {
              magnitude[cls[ids[j]]] += std::exp(ll[j] - shift) + scale * weight[ids[j]];
            }
            for (size_t k = 0; k < classes; ++k) {
              SCOPED_TRACE(testing::Message() << "spread=" << spread << " classes=" << classes << " E=" << E
                                              << " n=" << n << " k=" << k << " scale=" << scale);
              EXPECT_NEAR(got[k], want[k], double(n + 2) * DBL_EPSILON * magnitude[k] + double(n) * DBL_MIN);
            }
          }
        }
      }
    }
  }
}

TEST_P(ClassPosteriorKernelTest, ListedClassSumsExactValues) {
  // Classes 0..2 of five exemplars, weights 1/2^i; exps of 0 and -inf are exact on every target,
  // and so are these differences.
  const std::vector<uint16_t> cls = {2, 0, 1, 0, 2};
  const std::vector<double> table = ExemplarWeightClassTable(cls, std::vector<double>{1.0, 0.5, 0.25, 0.125, 0.0625});
  EXPECT_EQ(table[10], 0.0);   // the padding entry: weight 0,
  EXPECT_EQ(table[11], -1.0);  // no class
  const std::vector<uint32_t> ids = {3, 0, 1, 4};
  const std::vector<double> ll = {0.0, kNegInf, 0.0, 0.0};
  std::vector<double> sums(4, -1.0);
  ListedClassExpSums(ll.data(), ids.data(), ids.size(), table, 0.0, 0.0, 4, sums.data());
  EXPECT_EQ(sums, (std::vector<double>{2.0, 0.0, 1.0, 0.0}));
  ListedClassExpSums(ll.data(), ids.data(), ids.size(), table, 0.0, 2.0, 4, sums.data());
  // class 0: (1 - 2 * 0.125) + (1 - 2 * 0.5); class 2: (0 - 2 * 1) + (1 - 2 * 0.0625)
  EXPECT_EQ(sums, (std::vector<double>{0.75, 0.0, -1.125, 0.0}));
  // Without weights in the table (all 0), and an empty list.
  const std::vector<double> unweighted = ExemplarWeightClassTable(cls, {});
  ListedClassExpSums(ll.data(), ids.data(), ids.size(), unweighted, 0.0, 2.0, 4, sums.data());
  EXPECT_EQ(sums, (std::vector<double>{2.0, 0.0, 1.0, 0.0}));
  ListedClassExpSums(ll.data(), ids.data(), 0, unweighted, 0.0, 2.0, 4, sums.data());
  EXPECT_EQ(sums, std::vector<double>(4, 0.0));
}

}  // namespace
}  // namespace ul::kernels

// Compares the Highway class-posterior sums with their scalar references on every compiled
// target. The maximum is exact. Each SIMD exp is within 1 ulp of std::exp and all terms are
// positive, so another summation order moves a class sum by at most (n + 2) * eps relative
// (plus flushed subnormals, n * DBL_MIN absolute). The listed form's sums gather classes and
// weights by exemplar id and take a multiple of each weight off its exp: the same bound
// relative to the sum of the terms' magnitudes.
#include "kernels/class_posterior.h"

#include <cfloat>
#include <algorithm>
#include <array>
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
        const double max = MaxOfDoublesRef(ll.data() + 1, n);
        if (!std::isfinite(max)) continue;
        // Shifts at and above the maximum, and below it (values up to 250 nats over the shift,
        // as with a sampled shift, kernels/class_log_sums.cc).
        const double shift = max + std::array<double, 3>{0.0, 1.5, -250.0}[rng() % 3];
        std::vector<double> want(classes, -1.0), got(classes, -1.0);
        EXPECT_EQ(ClassExpSumsRef(ll.data() + 1, cls.data() + 1, n, shift, classes, want.data()), max);
        EXPECT_EQ(ClassExpSums(ll.data() + 1, cls.data() + 1, n, shift, classes, got.data()), max) << "n=" << n;
        for (size_t k = 0; k < classes; ++k) {
          SCOPED_TRACE(testing::Message() << "spread=" << spread << " classes=" << classes << " n=" << n
                                          << " k=" << k << " shift-max=" << shift - max);
          const double tol = double(n + 2) * DBL_EPSILON * want[k] + double(n) * DBL_MIN;
          EXPECT_NEAR(got[k], want[k], tol);
        }
      }
    }
  }
}

// Random dense values for the own-peak kernels: n entries of `classes` classes (the last one
// without entries), each class at its own level (some thousands of nats below the others), a
// class in three all -infinity, and scattered -infinity entries; one entry of offset (unaligned).
struct ClassedValues {
  std::vector<double> ll;
  std::vector<uint16_t> cls;
};
ClassedValues RandomClassedValues(std::mt19937& rng, size_t n, size_t classes, double spread) {
  std::vector<double> level(classes);
  for (double& l : level) l = rng() % 3 == 0 ? -std::uniform_real_distribution<double>(500.0, 5000.0)(rng) : 0.0;
  const size_t discarded = rng() % 3 == 0 ? rng() % classes : classes;  // all -infinity
  std::normal_distribution<double> value(0.0, spread);
  ClassedValues v{std::vector<double>(n + 1), std::vector<uint16_t>(n + 1)};
  for (size_t i = 0; i < n + 1; ++i) {
    const auto k = static_cast<uint16_t>(classes == 1 ? 0 : rng() % (classes - 1));
    v.cls[i] = k;
    v.ll[i] = k == discarded || rng() % 17 == 0 ? kNegInf : level[k] + value(rng);
  }
  return v;
}

TEST_P(ClassPosteriorKernelTest, ClassPeaksMatchReference) {
  std::mt19937 rng(21);
  for (size_t classes : {1, 2, 5, 8, 9, 17}) {
    for (size_t n : {0, 1, 3, 7, 8, 9, 31, 64, 100, 4693}) {
      const ClassedValues v = RandomClassedValues(rng, n, classes, 30.0);
      std::vector<double> want(classes, -1.0), got(classes, -1.0);
      ClassPeaksRef(v.ll.data() + 1, v.cls.data() + 1, n, classes, want.data());
      ClassPeaks(v.ll.data() + 1, v.cls.data() + 1, n, classes, got.data());
      EXPECT_EQ(got, want) << "classes=" << classes << " n=" << n;  // exact: maxima only
      EXPECT_EQ(want[classes - 1], classes == 1 && n > 0 ? want[0] : kNegInf);
    }
  }
}

TEST_P(ClassPosteriorKernelTest, ClassSumsAboutShiftsMatchReference) {
  std::mt19937 rng(22);
  for (double spread : {3.0, 50.0, 800.0}) {
    for (size_t classes : {1, 2, 5, 8, 9, 17}) {
      for (size_t n : {1, 3, 8, 9, 31, 64, 100, 4693}) {
        const ClassedValues v = RandomClassedValues(rng, n, classes, spread);
        std::vector<double> peaks(classes), shifts(classes);
        ClassPeaksRef(v.ll.data() + 1, v.cls.data() + 1, n, classes, peaks.data());
        // Each class about its own peak (or a little above it); 0 for a class without values.
        for (size_t k = 0; k < classes; ++k) shifts[k] = peaks[k] == kNegInf ? 0.0 : peaks[k] + (rng() % 2) * 0.7;
        std::vector<double> want(classes, -1.0), got(classes, -1.0);
        ClassExpSumsAboutShiftsRef(v.ll.data() + 1, v.cls.data() + 1, n, shifts.data(), classes, want.data());
        ClassExpSumsAboutShifts(v.ll.data() + 1, v.cls.data() + 1, n, shifts.data(), classes, got.data());
        for (size_t k = 0; k < classes; ++k) {
          SCOPED_TRACE(testing::Message() << "spread=" << spread << " classes=" << classes << " n=" << n
                                          << " k=" << k);
          // About its own peak a class sums >= e^-0.7 unless it has no value: nothing flushes that counts.
          if (peaks[k] != kNegInf) {
            EXPECT_GE(want[k], std::exp(-0.7) * (1 - 1e-9));  // the shift rounded at ~5,000 nats
          }
          EXPECT_NEAR(got[k], want[k], double(n + 2) * DBL_EPSILON * want[k] + double(n) * DBL_MIN);
        }
      }
    }
  }
}

TEST_P(ClassPosteriorKernelTest, EmptyAndExactValues) {
  std::vector<double> sums(3, -1.0);
  EXPECT_EQ(ClassExpSums(nullptr, nullptr, 0, 0.0, 3, sums.data()), kNegInf);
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
            std::vector<double> want_peaks(classes, -1.0), got_peaks(classes, -1.0);
            const bool peaks = rng() % 2 == 0;  // with and without the classes' peaks
            ListedClassExpSumsRef(ll.data() + 1, ids.data() + 1, n, table, shift, scale, classes, want.data(),
                                  want_peaks.data());
            ListedClassExpSums(ll.data() + 1, ids.data() + 1, n, table, shift, scale, classes, got.data(),
                               peaks ? got_peaks.data() : nullptr);
            if (peaks) {
              EXPECT_EQ(got_peaks, want_peaks);  // exact: maxima only
            }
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

// The listed form's sums each about its class's own shift, on lists of the own-peak cases'
// values (classes far apart, a class all -infinity, one without entries).
TEST_P(ClassPosteriorKernelTest, ListedClassSumsAboutShiftsMatchReference) {
  std::mt19937 rng(23);
  for (size_t classes : {1, 2, 5, 8, 9, 17}) {
    for (size_t E : {1, 9, 300, 4693}) {
      ClassedValues v = RandomClassedValues(rng, E, classes, 40.0);
      v.cls.erase(v.cls.begin());  // exemplar i's class: cls[i]
      const std::vector<double> table = ExemplarWeightClassTable(v.cls, {});
      std::vector<uint32_t> order(E);
      std::iota(order.begin(), order.end(), 0u);
      for (size_t n : {size_t{0}, size_t{1}, size_t{7}, size_t{8}, size_t{9}, size_t{31}, E / 3, E}) {
        if (n > E) continue;
        std::shuffle(order.begin(), order.end(), rng);
        std::vector<uint32_t> ids(order.begin(), order.begin() + n);
        ids.insert(ids.begin(), 0u);
        std::vector<double> ll(n + 1);
        for (size_t j = 1; j <= n; ++j) ll[j] = v.ll[ids[j] + 1];  // the exemplar's value
        std::vector<double> sums(classes), peaks(classes), shifts(classes);
        ListedClassExpSumsRef(ll.data() + 1, ids.data() + 1, n, table, 0.0, 0.0, classes, sums.data(), peaks.data());
        for (size_t k = 0; k < classes; ++k) shifts[k] = peaks[k] == kNegInf ? 0.0 : peaks[k];
        std::vector<double> want(classes, -1.0), got(classes, -1.0);
        ListedClassExpSumsAboutShiftsRef(ll.data() + 1, ids.data() + 1, n, table, shifts.data(), classes, want.data());
        ListedClassExpSumsAboutShifts(ll.data() + 1, ids.data() + 1, n, table, shifts.data(), classes, got.data());
        for (size_t k = 0; k < classes; ++k) {
          SCOPED_TRACE(testing::Message() << "classes=" << classes << " E=" << E << " n=" << n << " k=" << k);
          EXPECT_EQ(want[k] >= 1.0, peaks[k] != kNegInf);  // its peak adds exp(0) = 1
          EXPECT_NEAR(got[k], want[k], double(n + 2) * DBL_EPSILON * want[k] + double(n) * DBL_MIN);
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

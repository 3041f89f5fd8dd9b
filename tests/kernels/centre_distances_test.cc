// Compares the Highway centre-distance kernels with their scalar reference on every compiled
// target. Targets sum the padded dimensions in another order (vector lanes, fused multiply-add)
// than the reference's k = 0, 1, ...; all terms are >= 0, so the difference is at most
// stride * eps * the sum. A (q, row) pair must give the same bits in both entry points.
#include "kernels/centre_distances.h"

#include <algorithm>
#include <cfloat>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "hwy/tests/hwy_gtest.h"

namespace ul::kernels {
namespace {

class CentreDistancesTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(CentreDistancesTest);

TEST_P(CentreDistancesTest, MatchesScalarReference) {
  std::mt19937 rng(11);
  std::normal_distribution<float> value(0.0f, 2.0f);
  for (size_t dim : {1, 15, 16, 17, 35, 40, 41, 48, 64}) {  // 40, 41: either side of the 35-d path
    const size_t stride = PaddedCentreDim(dim);
    ASSERT_EQ(stride % kCentreAlignFloats, 0u);
    ASSERT_GE(stride, dim);
    for (size_t rows : {1, 2, 7, 33}) {
      // Unaligned buffers: one float of offset.
      std::vector<float> q(stride + 1, 0.0f), centres(rows * stride + 1, 0.0f);
      for (size_t k = 0; k < dim; ++k) q[1 + k] = value(rng);
      for (size_t r = 0; r < rows; ++r) {
        for (size_t k = 0; k < dim; ++k) centres[1 + r * stride + k] = value(rng);
      }
      if (rows > 1) std::memcpy(&centres[1 + stride], &q[1], dim * sizeof(float));  // distance 0
      std::vector<uint32_t> ids;
      for (size_t i = 0; i < 2 * rows; ++i) ids.push_back(static_cast<uint32_t>(rng() % rows));
      std::vector<float> want(ids.size()), got(ids.size()), all(rows), all_want(rows);
      SquaredDistancesRef(&q[1], &centres[1], stride, ids.data(), ids.size(), want.data());
      SquaredDistances(&q[1], &centres[1], stride, dim, ids.data(), ids.size(), got.data());
      SquaredDistancesRef(&q[1], &centres[1], stride, nullptr, rows, all_want.data());
      SquaredDistancesAll(&q[1], &centres[1], stride, rows, all.data());
      for (size_t i = 0; i < ids.size(); ++i) {
        SCOPED_TRACE(testing::Message() << "dim=" << dim << " rows=" << rows << " i=" << i);
        EXPECT_NEAR(got[i], want[i], float(stride) * FLT_EPSILON * want[i]);
        // Same pair, other entry point and position: the same bits.
        EXPECT_EQ(std::memcmp(&got[i], &all[ids[i]], sizeof(float)), 0);
      }
      for (size_t r = 0; r < rows; ++r) EXPECT_NEAR(all[r], all_want[r], float(stride) * FLT_EPSILON * all_want[r]);
      if (rows > 1) {
        EXPECT_EQ(all[1], 0.0f);
      }
    }
  }
  // An empty list writes nothing.
  float untouched = -1.0f;
  const std::vector<float> zero(16, 0.0f);
  SquaredDistances(zero.data(), zero.data(), 16, 16, nullptr, 0, &untouched);
  EXPECT_EQ(untouched, -1.0f);
}

// The 35-d stride (48 floats) has its own path (the query held in registers, the loop over k
// unrolled; on the AVX-512 targets in 256-bit halves that replay the 512-bit FMAs and
// SumOfLanes' additions): every list length and position gives the bits of the per-pair full
// scan.
TEST_P(CentreDistancesTest, PaddedFeatureStrideGivesPerPairBits) {
  std::mt19937 rng(13);
  std::normal_distribution<float> value(0.0f, 1.5f);
  constexpr size_t kDim = 35, kRows = 300;
  const size_t stride = PaddedCentreDim(kDim);
  std::vector<float> q(stride, 0.0f), centres(kRows * stride, 0.0f), all(kRows);
  for (size_t k = 0; k < kDim; ++k) q[k] = value(rng);
  for (size_t r = 0; r < kRows; ++r) {
    for (size_t k = 0; k < kDim; ++k) centres[r * stride + k] = value(rng);
  }
  SquaredDistancesAll(q.data(), centres.data(), stride, kRows, all.data());
  for (size_t n = 0; n <= 50; ++n) {
    std::vector<uint32_t> ids(n);
    for (uint32_t& id : ids) id = static_cast<uint32_t>(rng() % kRows);
    std::vector<float> got(n + 1, -1.0f);
    SquaredDistances(q.data(), centres.data(), stride, kDim, ids.data(), n, got.data());
    for (size_t i = 0; i < n; ++i) {
      ASSERT_EQ(std::memcmp(&got[i], &all[ids[i]], sizeof(float)), 0) << "n=" << n << " i=" << i;
    }
    EXPECT_EQ(got[n], -1.0f) << "n=" << n;  // nothing written past the list
  }
}

// The blocked full scan against its reference and against the list kernel's reference (the
// same terms, another order: dim * eps relative each way).
TEST_P(CentreDistancesTest, BlockedMatchesScalarReference) {
  std::mt19937 rng(12);
  std::normal_distribution<float> value(0.0f, 2.0f);
  constexpr size_t kB = kCentreAlignFloats;
  for (size_t dim : {1, 3, 4, 5, 35, 64}) {
    const size_t stride = PaddedCentreDim(dim);
    for (size_t centres : {1, 15, 16, 17, 100}) {
      const size_t num_blocks = (centres + kB - 1) / kB;
      std::vector<float> q(stride, 0.0f), rows(centres * stride, 0.0f),
          blocks(num_blocks * kB * dim + 1, std::numeric_limits<float>::infinity());
      for (size_t k = 0; k < dim; ++k) q[k] = value(rng);
      for (size_t c = 0; c < centres; ++c) {
        for (size_t k = 0; k < dim; ++k) {
          rows[c * stride + k] = value(rng);
          blocks[1 + ((c / kB) * dim + k) * kB + c % kB] = rows[c * stride + k];  // +1: unaligned
        }
      }
      std::vector<float> got(num_blocks * kB), want(num_blocks * kB), rows_want(centres);
      const float got_min = SquaredDistancesBlocked(q.data(), &blocks[1], dim, num_blocks, got.data());
      const float want_min = SquaredDistancesBlockedRef(q.data(), &blocks[1], dim, num_blocks, want.data());
      SquaredDistancesRef(q.data(), rows.data(), stride, nullptr, centres, rows_want.data());
      // The minimum is over real centres only: padding lanes are +infinity.
      EXPECT_EQ(got_min, *std::min_element(got.begin(), got.end()));
      EXPECT_NEAR(got_min, *std::min_element(rows_want.begin(), rows_want.end()), 2.0f * float(dim) * FLT_EPSILON * want_min);
      EXPECT_NEAR(got_min, want_min, 2.0f * float(dim) * FLT_EPSILON * want_min);
      for (size_t c = 0; c < num_blocks * kB; ++c) {
        SCOPED_TRACE(testing::Message() << "dim=" << dim << " centres=" << centres << " c=" << c);
        if (c >= centres) {
          EXPECT_EQ(got[c], std::numeric_limits<float>::infinity());
          continue;
        }
        EXPECT_NEAR(got[c], want[c], 2.0f * float(dim) * FLT_EPSILON * want[c]);
        if (c < centres) {
          EXPECT_NEAR(got[c], rows_want[c], 2.0f * float(dim) * FLT_EPSILON * rows_want[c]);
        }
      }
    }
  }
}

}  // namespace
}  // namespace ul::kernels

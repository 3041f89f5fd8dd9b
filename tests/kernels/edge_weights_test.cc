// Compares the Highway edge-weight kernel with its scalar reference on every compiled target.
// Both do the same IEEE operations in the same order (no FMA, correctly rounded sqrt), so the
// results must be bit-equal.
#include "kernels/edge_weights.h"

#include <cstring>
#include <random>
#include <vector>

#include "hwy/tests/hwy_gtest.h"

namespace ul::kernels {
namespace {

class EdgeWeightsTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(EdgeWeightsTest);

TEST_P(EdgeWeightsTest, MatchesScalarReference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> colour(0.0f, 255.0f);
  // Sizes straddle every vector width; offsets make loads unaligned.
  for (size_t n : {0, 1, 3, 7, 8, 9, 15, 16, 17, 31, 33, 64, 255, 1241}) {
    for (size_t offset : {0, 1, 3}) {
      std::vector<float> v[6];
      for (auto& a : v) {
        a.resize(n + offset);
        for (auto& x : a) x = colour(rng);
      }
      // Equal colours (weight 0) and extreme ones (the largest weight) are included.
      if (n > 2) {
        for (int c = 0; c < 3; ++c) {
          v[c][offset] = v[c + 3][offset];
          v[c][offset + 1] = 0.0f;
          v[c + 3][offset + 1] = 255.0f;
        }
      }
      std::vector<float> want(n), got(n);
      EdgeWeightsRef(v[0].data() + offset, v[1].data() + offset, v[2].data() + offset,
                     v[3].data() + offset, v[4].data() + offset, v[5].data() + offset, n, want.data());
      EdgeWeights(v[0].data() + offset, v[1].data() + offset, v[2].data() + offset,
                  v[3].data() + offset, v[4].data() + offset, v[5].data() + offset, n, got.data());
      // Bit equality: the edge order (and so the partition) depends on every bit.
      for (size_t i = 0; i < n; ++i) {
        ASSERT_EQ(std::memcmp(&want[i], &got[i], sizeof(float)), 0)
            << "n=" << n << " offset=" << offset << " i=" << i << ": " << want[i] << " vs " << got[i];
      }
      if (n > 2) {
        EXPECT_EQ(got[0], 0.0f);
        EXPECT_NEAR(got[1], 441.6730f, 1e-3f);
      }
    }
  }
}

}  // namespace
}  // namespace ul::kernels

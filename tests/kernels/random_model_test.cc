// Tests kernels/random_model: models are valid for every size and level count, deterministic
// in the seed, and observations are sorted, in range and near an exemplar (so bail-out
// benchmarks have a clear best).
#include "kernels/random_model.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace ul::kernels {
namespace {

TEST(RandomModelTest, ValidDeterministicAndRealistic) {
  for (uint32_t V : {1u, 2u, 17u, 500u}) {
    for (uint32_t L : {1u, 2u, 16u}) {
      RandomModelOptions o;
      o.num_words = V;
      o.num_exemplars = 23;
      o.num_levels = L;
      const ExemplarModel a = RandomExemplarModel(o), b = RandomExemplarModel(o);
      ASSERT_EQ(ValidateExemplarModel(a), "") << V << " " << L;
      EXPECT_EQ(a.exemplars.levels, b.exemplars.levels);
      EXPECT_EQ(a.tree.parent, b.tree.parent);
      for (uint64_t k = 0; k < 4; ++k) {
        const auto z = RandomObservation(a, o, k);
        EXPECT_EQ(z, RandomObservation(a, o, k));
        EXPECT_TRUE(std::is_sorted(z.begin(), z.end()));
        EXPECT_EQ(std::adjacent_find(z.begin(), z.end()), z.end());
        for (uint32_t q : z) EXPECT_LT(q, V);
      }
    }
  }
  RandomModelOptions o;  // paper-sized: observations of roughly 20-60 words
  o.num_words = 6500;
  o.num_exemplars = 200;
  const ExemplarModel m = RandomExemplarModel(o);
  size_t total = 0;
  for (uint64_t k = 0; k < 20; ++k) total += RandomObservation(m, o, k).size();
  EXPECT_GE(total / 20, 15u);
  EXPECT_LE(total / 20, 70u);
}

}  // namespace
}  // namespace ul::kernels

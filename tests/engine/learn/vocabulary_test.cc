// tests/engine/learn/vocabulary_test.cc
// The batched FAISS leader-follower against the one-by-one reference: identical centres, counts
// and order bit for bit (both decide with the same double distance), over batch sizes, learning
// rates, thresholds and data where centres move inside a batch; plus the standardiser.
#include "engine/learn/vocabulary.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <limits>

#include "engine/learn/faiss_threads.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/synthetic_data.h"

namespace ul::learn {
namespace {

void ExpectSame(const Vocabulary& a, const Vocabulary& b) {
  ASSERT_EQ(a.dim, b.dim);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.counts, b.counts);
  ASSERT_EQ(a.centres.size(), b.centres.size());
  for (size_t i = 0; i < a.centres.size(); ++i) ASSERT_EQ(a.centres[i], b.centres[i]) << "float " << i;
}

TEST(LeaderFollowerTest, BatchedEqualsOneByOne) {
  const size_t dim = 35;
  const std::vector<float> x = ClusteredFeatures(1500, dim, 40, 1.0f, 7);
  for (float tau : {8.0f, 11.0f}) {
    for (float rate : {0.0f, 0.3f}) {
      for (uint32_t batch : {1u, 17u, 256u, 5000u}) {
        SCOPED_TRACE(testing::Message() << "tau=" << tau << " rate=" << rate << " batch=" << batch);
        LeaderFollowerConfig c;
        c.tau = tau;
        c.learning_rate = rate;
        c.batch_size = batch;
        c.seed = 11;
        auto ref = LeaderFollowerRef(x.data(), 1500, dim, c);
        auto fast = LeaderFollower(x.data(), 1500, dim, c);
        ASSERT_TRUE(ref.ok() && fast.ok());
        EXPECT_GT(ref->size(), 1u);
        ExpectSame(*ref, *fast);
      }
    }
  }
}

// FAISS's searches run on the calling thread (engine/learn/faiss_threads.h): inside the guard an
// OpenMP region has one thread, whatever the caller's setting, and the setting comes back after.
TEST(FaissOnCallingThreadTest, OneThreadInsideAndTheCallersCountAfter) {
  const int before = omp_get_max_threads();
  omp_set_num_threads(3);
  {
    const FaissOnCallingThread guard;
    EXPECT_EQ(omp_get_max_threads(), 1);
    int team = 0;
#pragma omp parallel
    {
#pragma omp single
      team = omp_get_num_threads();
    }
    EXPECT_EQ(team, 1);
    {
      const FaissOnCallingThread nested;
      EXPECT_EQ(omp_get_max_threads(), 1);
    }
    EXPECT_EQ(omp_get_max_threads(), 1);
  }
  EXPECT_EQ(omp_get_max_threads(), 3);
  omp_set_num_threads(before);
}

TEST(LeaderFollowerTest, MaxWordsAndInputOrderMatchReference) {
  const std::vector<float> x = ClusteredFeatures(800, 8, 30, 0.5f, 3);
  LeaderFollowerConfig c;
  c.tau = 1.0f;
  c.max_words = 25;
  c.seed = 0;
  auto ref = LeaderFollowerRef(x.data(), 800, 8, c);
  auto fast = LeaderFollower(x.data(), 800, 8, c);
  ASSERT_TRUE(ref.ok() && fast.ok());
  EXPECT_EQ(fast->size(), 25u);
  ExpectSame(*ref, *fast);
}

TEST(LeaderFollowerTest, DeterministicForSeedAndSeedMatters) {
  const std::vector<float> x = ClusteredFeatures(1000, 35, 30, 1.0f, 5);
  LeaderFollowerConfig c;
  c.tau = 6.0f;
  auto a = LeaderFollower(x.data(), 1000, 35, c);
  auto b = LeaderFollower(x.data(), 1000, 35, c);
  ASSERT_TRUE(a.ok() && b.ok());
  ExpectSame(*a, *b);
  c.seed = 99;
  auto other = LeaderFollower(x.data(), 1000, 35, c);
  ASSERT_TRUE(other.ok());
  EXPECT_NE(a->centres, other->centres);
  size_t total = 0;
  for (uint32_t n : a->counts) total += n;
  EXPECT_EQ(total, 1000u);
}

TEST(LeaderFollowerTest, RejectsBadInput) {
  const std::vector<float> x = {1.0f, 2.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f};
  LeaderFollowerConfig c;
  auto r = LeaderFollower(x.data(), 2, 2, c);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("vector 1"), std::string::npos) << r.status().message();
  EXPECT_FALSE(LeaderFollower(x.data(), 0, 2, c).ok());
  c.tau = -1.0f;
  EXPECT_FALSE(LeaderFollower(x.data(), 1, 2, c).ok());
}

TEST(StandardiserTest, ZeroMeanUnitSpreadAndConstantDimension) {
  std::vector<float> x = {1, 5, 3, 5, 5, 5};  // 3 rows of 2: dim 1 constant
  auto s = FitStandardiser(x.data(), 3, 2);
  ASSERT_TRUE(s.ok());
  EXPECT_FLOAT_EQ(s->mean[0], 3.0f);
  EXPECT_FLOAT_EQ(s->inv_std[1], 1.0f);
  s->Apply(x.data(), 3);
  EXPECT_NEAR(x[0] + x[2] + x[4], 0.0f, 1e-6f);
  EXPECT_NEAR(x[0] * x[0] + x[2] * x[2] + x[4] * x[4], 3.0f, 1e-5f);
  EXPECT_EQ(x[1], 0.0f);
  EXPECT_FALSE(FitStandardiser(x.data(), 0, 2).ok());
}

}  // namespace
}  // namespace ul::learn

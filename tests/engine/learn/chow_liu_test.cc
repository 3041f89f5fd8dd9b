// tests/engine/learn/chow_liu_test.cc
// The Chow-Liu learner against brute force: pair mutual information against the textbook sum
// over the dense joint distribution (agree to 1e-12); the tree's total MI against an exhaustive
// search over every labelled tree (Pruefer sequences, V <= 6) and against Kruskal on the dense
// MI matrix (V = 40). Trees with equal total MI are equally good, so totals are compared, to
// 1e-9 relative (sums of a few dozen doubles).
#include "engine/learn/chow_liu.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "engine/learn/synthetic_data.h"

namespace ul::learn {
namespace {

// MI from the dense binary matrix, as in a textbook.
double BruteMi(const std::vector<std::vector<uint8_t>>& z, size_t a, size_t b) {
  double joint[2][2] = {{0, 0}, {0, 0}};
  for (const auto& row : z) joint[row[a]][row[b]] += 1.0;
  const double n = static_cast<double>(z.size());
  double mi = 0.0;
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      const double p = joint[i][j] / n;
      const double pa = (joint[i][0] + joint[i][1]) / n, pb = (joint[0][j] + joint[1][j]) / n;
      if (p > 0) mi += p * std::log(p / (pa * pb));
    }
  }
  return std::max(0.0, mi);
}

std::vector<std::vector<uint8_t>> Dense(const Observations& obs) {
  std::vector<std::vector<uint8_t>> z(obs.size(), std::vector<uint8_t>(obs.num_words, 0));
  for (size_t r = 0; r < obs.size(); ++r) {
    for (uint32_t w : obs.row(r)) z[r][w] = 1;
  }
  return z;
}

Observations Random(size_t n, uint32_t V, uint64_t seed) {
  // Correlated words: each row draws a latent bit that raises the odds of the even words.
  std::mt19937_64 rng(seed);
  Observations obs;
  obs.num_words = V;
  for (size_t r = 0; r < n; ++r) {
    const bool latent = rng() % 2;
    std::vector<uint32_t> row;
    for (uint32_t q = 0; q < V; ++q) {
      const unsigned odds = (latent && q % 2 == 0) ? 2 : (q % 3 == 0 ? 9 : 5);
      if (rng() % odds == 0) row.push_back(q);
    }
    obs.Append(row);
  }
  return obs;
}

TEST(ChowLiuTest, PairMutualInformationMatchesDenseSum) {
  const Observations obs = Random(300, 8, 1);
  const auto z = Dense(obs);
  std::vector<uint64_t> count(8, 0);
  for (uint32_t w : obs.words) ++count[w];
  for (size_t a = 0; a < 8; ++a) {
    for (size_t b = 0; b < 8; ++b) {
      if (a == b) continue;
      uint64_t ab = 0;
      for (const auto& row : z) ab += row[a] && row[b];
      EXPECT_NEAR(PairMutualInformation(count[a], count[b], ab, z.size()), BruteMi(z, a, b), 1e-12);
    }
  }
  // Two words that never co-occur still share information.
  EXPECT_GT(PairMutualInformation(40, 50, 0, 100), 0.05);
  EXPECT_EQ(PairMutualInformation(0, 50, 0, 100), 0.0);
}

// Every labelled tree on V vertices via Pruefer sequences; best total brute-force MI.
double ExhaustiveBestTreeMi(const std::vector<std::vector<uint8_t>>& z, size_t V) {
  std::vector<std::vector<double>> mi(V, std::vector<double>(V, 0.0));
  for (size_t a = 0; a < V; ++a)
    for (size_t b = a + 1; b < V; ++b) mi[a][b] = mi[b][a] = BruteMi(z, a, b);
  std::vector<size_t> seq(V - 2, 0);
  double best = -1.0;
  while (true) {
    std::vector<size_t> degree(V, 1);
    for (size_t s : seq) ++degree[s];
    double total = 0.0;
    for (size_t s : seq) {
      size_t leaf = 0;
      while (degree[leaf] != 1) ++leaf;
      total += mi[leaf][s];
      --degree[leaf];
      --degree[s];
    }
    size_t u = V, v = V;
    for (size_t q = 0; q < V; ++q) {
      if (degree[q] == 1) (u == V ? u : v) = q;
    }
    total += mi[u][v];
    best = std::max(best, total);
    size_t i = 0;
    while (i < seq.size() && ++seq[i] == V) seq[i++] = 0;
    if (i == seq.size()) break;
  }
  return best;
}

TEST(ChowLiuTest, TreeMatchesExhaustiveSearch) {
  for (uint32_t V : {3u, 4u, 5u, 6u}) {
    for (uint64_t seed : {1u, 2u, 3u}) {
      const Observations obs = Random(120, V, seed * 10 + V);
      ChowLiuStats stats;
      auto tree = LearnChowLiuTree(obs, {}, &stats);
      ASSERT_TRUE(tree.ok());
      const double want = ExhaustiveBestTreeMi(Dense(obs), V);
      EXPECT_NEAR(TreeMutualInformation(tree->parent, obs), want, 1e-9 * (1 + want)) << "V=" << V;
      EXPECT_NEAR(stats.total_mi_nats, want, 1e-9 * (1 + want));
    }
  }
}

TEST(ChowLiuTest, TreeMatchesKruskalOnDenseMi) {
  const uint32_t V = 40;
  const Observations obs = Random(400, V, 77);
  const auto z = Dense(obs);
  struct Edge {
    double mi;
    uint32_t a, b;
  };
  std::vector<Edge> edges;
  for (uint32_t a = 0; a < V; ++a)
    for (uint32_t b = a + 1; b < V; ++b) edges.push_back({BruteMi(z, a, b), a, b});
  std::sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) { return x.mi > y.mi; });
  std::vector<uint32_t> root(V);
  std::iota(root.begin(), root.end(), 0u);
  auto find = [&](uint32_t x) {
    while (root[x] != x) x = root[x] = root[root[x]];
    return x;
  };
  double want = 0.0;
  for (const auto& e : edges) {
    const uint32_t ra = find(e.a), rb = find(e.b);
    if (ra != rb) {
      root[ra] = rb;
      want += e.mi;
    }
  }
  auto tree = LearnChowLiuTree(obs, {});
  ASSERT_TRUE(tree.ok());
  EXPECT_NEAR(TreeMutualInformation(tree->parent, obs), want, 1e-9 * want);
}

TEST(ChowLiuTest, TablesAreSmoothedAndTreeIsValid) {
  Observations obs = TopicObservations(500, 300, 10, 12, 4);  // many words never seen
  ChowLiuStats stats;
  auto tree = LearnChowLiuTree(obs, {}, &stats);
  ASSERT_TRUE(tree.ok());
  kernels::ExemplarModel m;
  m.tree = *tree;
  m.exemplars.num_words = 300;
  m.exemplars.level_pe1.assign(600, 0.5f);
  EXPECT_EQ(kernels::ValidateExemplarModel(m), "");
  for (size_t q = 0; q < 300; ++q) {
    for (float p : {tree->p_z1[q], tree->p_z1_given_p0[q], tree->p_z1_given_p1[q]}) {
      EXPECT_GT(p, 0.0f);
      EXPECT_LT(p, 1.0f);
    }
  }
  EXPECT_EQ(stats.num_words, 300u);
  EXPECT_GT(stats.unseen_words, 0u);
  EXPECT_GT(stats.depth, 0u);
  EXPECT_GT(stats.leaves, 0u);
}

TEST(ChowLiuTest, RejectsBadInput) {
  Observations empty;
  empty.num_words = 5;
  EXPECT_FALSE(LearnChowLiuTree(empty, {}).ok());
  Observations bad;
  bad.num_words = 3;
  bad.words = {1, 7};
  bad.offsets = {0, 2};
  auto r = LearnChowLiuTree(bad, {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("word 7"), std::string::npos) << r.status().message();
  ChowLiuConfig c;
  c.smoothing = 0.0;
  EXPECT_FALSE(LearnChowLiuTree(Random(10, 3, 1), c).ok());
}

}  // namespace
}  // namespace ul::learn

// tests/engine/mrf/message_graph_test.cc
// BuildMessageGraph's layout against a plain reference: the internal edge order is what
// std::stable_sort by (lower node, higher node) gives, every node's slots are its edges to lower
// nodes then to higher ones in internal order, and every slot's matrices are the model's.
#include "engine/mrf/message_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "engine/mrf/random_model.h"

namespace ul::mrf {
namespace {

std::vector<int32_t> Plain(const internal::IndexArray& v) { return {v.begin(), v.end()}; }

void ExpectLayoutMatchesReference(const PairwiseModel& model) {
  const internal::MessageGraph g = internal::BuildMessageGraph(model);
  const int N = model.num_nodes(), L = model.num_labels(), P = g.padded;
  const size_t E = model.num_edges();
  const auto& edges = model.edges();
  const auto lo = [&](size_t e) { return std::min(edges[e].s, edges[e].t); };
  const auto hi = [&](size_t e) { return std::max(edges[e].s, edges[e].t); };

  std::vector<int32_t> order(E);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) {
    return std::pair(lo(size_t(x)), hi(size_t(x))) < std::pair(lo(size_t(y)), hi(size_t(y)));
  });
  ASSERT_EQ(Plain(g.model_edge), order);
  std::vector<int32_t> want_a(E), want_b(E);
  for (size_t e = 0; e < E; ++e) {
    want_a[e] = lo(size_t(order[e]));
    want_b[e] = hi(size_t(order[e]));
  }
  ASSERT_EQ(Plain(g.a), want_a);
  ASSERT_EQ(Plain(g.b), want_b);

  // Slots: edges with b == i, then those with a == i, each in internal order.
  std::vector<int32_t> want_adj, want_begin{0}, want_mid;
  for (int i = 0; i < N; ++i) {
    for (size_t e = 0; e < E; ++e) {
      if (want_b[e] == i) want_adj.push_back(int32_t(e));
    }
    want_mid.push_back(int32_t(want_adj.size()));
    for (size_t e = 0; e < E; ++e) {
      if (want_a[e] == i) want_adj.push_back(int32_t(e));
    }
    want_begin.push_back(int32_t(want_adj.size()));
  }
  ASSERT_EQ(Plain(g.adj), want_adj);
  ASSERT_EQ(Plain(g.adj_begin), want_begin);
  ASSERT_EQ(Plain(g.adj_mid), want_mid);

  const bool per_edge = model.num_matrices() >= E;
  int32_t lower_slots_seen = 0;
  for (int i = 0; i < N; ++i) {
    for (int k = g.adj_begin[i]; k < g.adj_begin[i + 1]; ++k) {
      const int32_t e = g.adj[k];
      const bool lower = k < g.adj_mid[i];
      ASSERT_EQ(g.adj_other[k], lower ? want_a[e] : want_b[e]);
      ASSERT_EQ(g.adj_send[k], lower ? g.backward_offset[e] : g.forward_offset[e]);
      ASSERT_EQ(g.adj_read[k], lower ? g.forward_offset[e] : g.backward_offset[e]);
      // A matrix per edge: the backward ones in the order the backward pass sends along them.
      if (per_edge && lower) {
        ASSERT_EQ(g.backward_offset[e], int32_t(E) + lower_slots_seen);
        ++lower_slots_seen;
      }
    }
  }
  for (size_t e = 0; e < E; ++e) {
    const Edge& edge = edges[size_t(order[e])];
    const auto m = model.matrix(edge.matrix);
    for (int r = 0; r < L; ++r) {
      for (int c = 0; c < L; ++c) {
        const float st = m[size_t(r) * L + c];
        const float want = edge.s < edge.t ? st : m[size_t(c) * L + r];  // rows by a's label
        ASSERT_EQ(g.forward(e)[r * P + c], want) << "edge " << e;
        ASSERT_EQ(g.backward(e)[c * P + r], want) << "edge " << e;
      }
    }
  }
}

// Edges in the order a window's come (sorted runs of one lower node), then `scrambled` of them
// moved to random places, with repeated pairs (kept in model order: their matrices differ), a
// hub node with more edges than an insertion-sorted run takes, in both orientations.
PairwiseModel RunsModel(int nodes, int matrices, int scrambled, uint64_t seed) {
  std::mt19937 rng{uint32_t(seed)};
  PairwiseModel model(nodes, 3);
  std::uniform_real_distribution<float> cost(0.0f, 1.0f);
  for (int m = 0; m < std::max(1, matrices); ++m) {
    std::vector<float> c(9);
    for (float& v : c) v = cost(rng);
    EXPECT_TRUE(model.AddMatrix(c).ok());
  }
  std::vector<std::pair<int, int>> pairs;
  for (int a = 0; a < nodes; ++a) {
    for (int b = a + 1; b < nodes; ++b) {
      if (a == 0 || rng() % 4 == 0) pairs.emplace_back(a, b);  // node 0: the hub
      if (rng() % 16 == 0) pairs.emplace_back(a, b);           // a repeated pair
    }
  }
  for (int n = 0; n < scrambled; ++n) {
    const size_t from = rng() % pairs.size(), to = rng() % pairs.size();
    const auto moved = pairs[from];
    pairs.erase(pairs.begin() + std::ptrdiff_t(from));
    pairs.insert(pairs.begin() + std::ptrdiff_t(to), moved);
  }
  if (matrices == 0) {  // one matrix per edge
    for (size_t e = 1; e < pairs.size(); ++e) {
      std::vector<float> c(9);
      for (float& v : c) v = cost(rng);
      EXPECT_TRUE(model.AddMatrix(c).ok());
    }
  }
  for (size_t e = 0; e < pairs.size(); ++e) {
    auto [s, t] = pairs[e];
    if (rng() % 3 == 0) std::swap(s, t);
    const int matrix = matrices == 0 ? int(e) : int(e % size_t(matrices));
    EXPECT_TRUE(model.AddEdge(s, t, matrix).ok());
  }
  return model;
}

TEST(MrfMessageGraph, LayoutMatchesStableSortReference) {
  for (const int matrices : {0, 1, 3}) {
    for (const int scrambled : {0, 5, 400}) {
      SCOPED_TRACE("runs, matrices " + std::to_string(matrices) + " scrambled " +
                   std::to_string(scrambled));
      ExpectLayoutMatchesReference(RunsModel(150, matrices, scrambled, 11 + scrambled));
    }
  }
  for (const uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE("random, seed " + std::to_string(seed));
    ExpectLayoutMatchesReference(MakeRandomModel(
        {.num_nodes = 80, .num_labels = 4, .num_edges = 900, .locality = 0, .seed = seed}));
  }
  ExpectLayoutMatchesReference(PairwiseModel(5, 2));  // no edges
  ExpectLayoutMatchesReference(PairwiseModel(0, 1));  // no nodes
}

}  // namespace
}  // namespace ul::mrf

// tests/engine/mrf/trws_passes_test.cc
// The vector TRW-S passes, labelling and ICM (trws_passes.h) against their scalar references on
// random models, on every SIMD target this machine runs: the same messages, bound and labels to
// the bit, for label counts on every padded width (8 to 32) and beyond (the scalar fallback),
// with one matrix per edge and with a shared pool as the labeller's windows have.
#include "engine/mrf/trws_passes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "engine/mrf/random_model.h"
#include "simd/targets.h"

namespace ul::mrf {
namespace {

// A random model with `matrices` shared matrices (0: one per edge, as MakeRandomModel gives).
// With `ordered`, every edge (s, t) has s < t, so a node's edges with one matrix share one
// orientation of it. With `symmetric`, the shared matrices are symmetric (as the labeller's
// spatial and Potts ones), so the layout keeps one orientation of each.
PairwiseModel Model(int nodes, int labels, int edges, int matrices, uint64_t seed,
                    int locality = 20, bool ordered = false, bool symmetric = false) {
  const PairwiseModel general = MakeRandomModel({.num_nodes = nodes, .num_labels = labels,
                                                 .num_edges = edges, .locality = locality,
                                                 .seed = seed});
  if (matrices == 0) return general;
  PairwiseModel shared(nodes, labels);
  for (int i = 0; i < nodes; ++i) {
    std::copy(general.unary(i).begin(), general.unary(i).end(), shared.unary(i).begin());
  }
  for (int m = 0; m < matrices; ++m) {
    const auto costs = general.matrix(m);
    std::vector<float> matrix(costs.begin(), costs.end());
    for (int r = 0; symmetric && r < labels; ++r) {
      for (int c = 0; c < r; ++c) matrix[size_t(r) * labels + c] = matrix[size_t(c) * labels + r];
    }
    EXPECT_EQ(shared.AddMatrix(matrix).value(), m);
  }
  for (size_t e = 0; e < general.num_edges(); ++e) {
    const Edge& edge = general.edges()[e];
    const int s = ordered ? std::min(edge.s, edge.t) : edge.s;
    const int t = ordered ? std::max(edge.s, edge.t) : edge.t;
    EXPECT_TRUE(shared.AddEdge(s, t, int(e % matrices)).ok());
  }
  return shared;
}

struct Case {
  int labels, matrices;
};
const Case kCases[] = {{2, 0}, {3, 2}, {5, 2}, {5, 0}, {7, 0}, {7, 3}, {8, 2},
                       {9, 0}, {12, 2}, {20, 2}, {24, 0}, {30, 2}, {33, 2}};

class TargetGuard {
 public:
  ~TargetGuard() { simd::ForceTarget("best"); }
};

// The bits of each float: messages must agree to the bit (+0 and -0 included).
std::vector<uint32_t> Bits(const std::vector<float>& v) {
  std::vector<uint32_t> bits(v.size());
  std::memcpy(bits.data(), v.data(), v.size() * sizeof(float));
  return bits;
}

// The passes and labellings of `model` on the current target against the references.
void ExpectPassesMatchReference(const PairwiseModel& model) {
  const internal::MessageGraph g = internal::BuildMessageGraph(model);
  std::vector<float> gamma(g.num_nodes);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uni(0.2f, 1.0f);
  for (float& v : gamma) v = uni(rng);
  std::vector<float> got(g.a.size() * g.padded, 0.0f), want = got;
  for (int pass = 0; pass < 3; ++pass) {
    internal::TrwsForwardPass(g, gamma.data(), got.data());
    internal::TrwsForwardPassRef(g, gamma.data(), want.data());
    ASSERT_EQ(Bits(got), Bits(want)) << "forward pass " << pass;
    for (bool descending : {true, false}) {
      std::vector<int> x, y;
      internal::ExtractStoredLabels(g, descending, got.data(), &x);
      internal::ExtractStoredLabelsRef(g, descending, want.data(), &y);
      ASSERT_EQ(x, y) << "labels, descending " << descending;
    }
    const double b_got = internal::TrwsBackwardPass(g, gamma.data(), got.data(), 0.5);
    const double b_want = internal::TrwsBackwardPassRef(g, gamma.data(), want.data(), 0.5);
    ASSERT_EQ(Bits(got), Bits(want)) << "backward pass " << pass;
    ASSERT_EQ(b_got, b_want) << "bound, pass " << pass;
  }
}

TEST(MrfTrwsPasses, VectorPassesMatchReferenceOnEveryTarget) {
  TargetGuard guard;
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    for (const Case& c : kCases) {
      SCOPED_TRACE(target + " L " + std::to_string(c.labels) + " matrices " +
                   std::to_string(c.matrices));
      ExpectPassesMatchReference(Model(60, c.labels, 240, c.matrices, 17 + c.labels));
    }
  }
}

// Nodes with dozens of edges each way, as KITTI windows have: the AVX-512 passes send sixteen
// edges at once (lanes = edges) with one shared matrix (every block of sixteen when the edges
// are ordered) or mixed ones (a pool of at most 32 oriented matrices: 9 or 16 shared, 18 or
// 32 oriented; 17 or 30 symmetric ones, one orientation each), the others in pairs (one matrix
// per edge: 0, or 17 shared, 34 oriented).
TEST(MrfTrwsPasses, DenseNodesMatchReferenceOnEveryTarget) {
  TargetGuard guard;
  struct Pool {
    int matrices;
    bool symmetric;
  };
  const Pool kPools[] = {{0, false},  {1, false},  {2, false}, {3, false}, {9, false},
                         {16, false}, {17, false}, {17, true}, {30, true}};
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    for (const int labels : {1, 2, 5, 7, 8}) {
      for (const Pool& pool : kPools) {
        for (const bool ordered : {true, false}) {
          SCOPED_TRACE(target + " L " + std::to_string(labels) + " matrices " +
                       std::to_string(pool.matrices) + " symmetric " +
                       std::to_string(pool.symmetric) + " ordered " + std::to_string(ordered));
          ExpectPassesMatchReference(Model(120, labels, 3000, pool.matrices,
                                           7 * labels + pool.matrices, /*locality=*/0, ordered,
                                           pool.symmetric));
        }
      }
    }
  }
}

// A symmetric shared matrix is laid out once (both orientations the same slot), any other
// twice, and every edge's matrices are the model's in its two orientations.
TEST(MrfTrwsPasses, LayoutKeepsOneOrientationOfSymmetricMatrices) {
  for (const bool symmetric : {false, true}) {
    SCOPED_TRACE("symmetric " + std::to_string(symmetric));
    const int L = 5, P = internal::PaddedLabels(L);
    const PairwiseModel model = Model(40, L, 200, 3, 11, 20, false, symmetric);
    const internal::MessageGraph g = internal::BuildMessageGraph(model);
    EXPECT_EQ(g.pool.size(), size_t(symmetric ? 3 : 6) * L * P);
    for (size_t e = 0; e < g.a.size(); ++e) {
      const Edge& edge = model.edges()[size_t(g.model_edge[e])];
      const auto m = model.matrix(edge.matrix);
      for (int r = 0; r < L; ++r) {
        for (int c = 0; c < L; ++c) {
          // forward(e): rows by the lower node's label; backward(e) its transpose.
          const float st = m[size_t(r) * L + c];
          const float want = edge.s < edge.t ? st : m[size_t(c) * L + r];
          ASSERT_EQ(g.forward(e)[r * P + c], want);
          ASSERT_EQ(g.backward(e)[c * P + r], want);
        }
      }
      if (symmetric) {
        EXPECT_EQ(g.forward(e), g.backward(e));
      }
    }
  }
}

TEST(MrfTrwsPasses, IcmVisitingStaleNodesMatchesFullSweeps) {
  TargetGuard guard;
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    internal::IcmScratch scratch;
    for (const Case& c : kCases) {
      for (int sweeps : {1, 2, 5, 50}) {
        SCOPED_TRACE(target + " L " + std::to_string(c.labels) + " sweeps " +
                     std::to_string(sweeps));
        const PairwiseModel model = Model(80, c.labels, 300, c.matrices, 5 + c.labels);
        const internal::MessageGraph g = internal::BuildMessageGraph(model);
        std::mt19937 rng{uint32_t(sweeps)};
        std::vector<int> start(g.num_nodes);
        for (int& v : start) v = int(rng() % uint32_t(c.labels));
        std::vector<int> got = start, want = start;
        internal::PolishIcm(g, sweeps, &got, &scratch);
        internal::PolishIcmRef(g, sweeps, &want);
        ASSERT_EQ(got, want);
        EXPECT_LE(model.Energy(got), model.Energy(start));
      }
    }
  }
}

TEST(MrfTrwsPasses, SolveMatchesScalarReference) {
  for (const Case& c : kCases) {
    SCOPED_TRACE("L " + std::to_string(c.labels) + " matrices " + std::to_string(c.matrices));
    const PairwiseModel model = Model(120, c.labels, 500, c.matrices, 99 + c.labels);
    const TrwsOptions options{.max_iterations = 15};
    const SolveResult got = SolveTrws(model, options).value();
    const SolveResult want = internal::SolveTrwsReference(model, options).value();
    EXPECT_EQ(got.labels, want.labels);
    EXPECT_EQ(got.energy, want.energy);
    EXPECT_EQ(got.bound_history, want.bound_history);
    EXPECT_EQ(got.energy_history, want.energy_history);
    EXPECT_LE(got.lower_bound, got.energy + 1e-4);
  }
}

// SolveTrws reuses work between labellings (a labelling read before, in either direction, is
// not polished again; a polished one equal to the best so far takes its energy): the same
// labels, energies and history as reading, polishing and evaluating every labelling afresh.
TEST(MrfTrwsPasses, SolveMatchesPlainLabellingEveryTime) {
  for (const int matrices : {0, 2}) {
    for (const int every : {1, 3}) {
      SCOPED_TRACE("matrices " + std::to_string(matrices) + " labels every " +
                   std::to_string(every));
      // Few labels and strong costs: the labellings settle, so the reuse is taken.
      const PairwiseModel model = Model(60, 2, 150, matrices, 5 + matrices);
      const int kIterations = 12;
      const TrwsOptions options{.max_iterations = kIterations, .bound_tolerance = -1,
                                .gap_tolerance = -1, .labels_every = every};
      const SolveResult got = SolveTrws(model, options).value();

      const internal::MessageGraph g = internal::BuildMessageGraph(model);
      std::vector<float> gamma(g.num_nodes);
      for (int i = 0; i < g.num_nodes; ++i) {
        gamma[i] = 1.0f / float(std::max({1, g.adj_mid[i] - g.adj_begin[i],
                                          g.adj_begin[i + 1] - g.adj_mid[i]}));
      }
      std::vector<float> msg(g.a.size() * g.padded, 0.0f);
      double best = std::numeric_limits<double>::infinity();
      std::vector<int> best_labels, labels;
      std::vector<double> history;
      auto consider = [&](bool descending) {
        internal::ExtractStoredLabelsRef(g, descending, msg.data(), &labels);
        internal::PolishIcmRef(g, options.polish_sweeps, &labels);
        const double energy = model.Energy(labels);
        if (energy < best) {
          best = energy;
          best_labels = labels;
        }
      };
      for (int iter = 1; iter <= kIterations; ++iter) {
        const bool label_now = iter % every == 0 || iter == kIterations;
        internal::TrwsForwardPassRef(g, gamma.data(), msg.data());
        if (label_now) consider(true);
        internal::TrwsBackwardPassRef(g, gamma.data(), msg.data(), model.constant());
        if (label_now) consider(false);
        history.push_back(best);
      }
      EXPECT_EQ(got.labels, best_labels);
      EXPECT_EQ(got.energy, best);
      EXPECT_EQ(got.energy_history, history);
    }
  }
}

}  // namespace
}  // namespace ul::mrf

// tests/engine/mrf/trws_passes_test.cc
// The vector TRW-S passes, labelling and ICM (trws_passes.h) against their scalar references on
// random models, on every SIMD target this machine runs: the same messages, bound and labels to
// the bit, for label counts on every padded width (8 to 32) and beyond (the scalar fallback),
// with one matrix per edge and with a shared pool as the labeller's windows have.
#include "engine/mrf/trws_passes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <string>

#include "engine/mrf/random_model.h"
#include "simd/targets.h"

namespace ul::mrf {
namespace {

// A random model with `matrices` shared matrices (0: one per edge, as MakeRandomModel gives).
// With `ordered`, every edge (s, t) has s < t, so a node's edges with one matrix share one
// orientation of it.
PairwiseModel Model(int nodes, int labels, int edges, int matrices, uint64_t seed,
                    int locality = 20, bool ordered = false) {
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
    EXPECT_EQ(shared.AddMatrix({costs.begin(), costs.end()}).value(), m);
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
// are ordered) or mixed ones (a pool of at most 16 oriented matrices), the others in pairs
// (one matrix per edge: 0, or 9 shared, 18 oriented).
TEST(MrfTrwsPasses, DenseNodesMatchReferenceOnEveryTarget) {
  TargetGuard guard;
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    for (const int labels : {1, 2, 5, 7, 8}) {
      for (const int matrices : {0, 1, 2, 3, 9}) {
        for (const bool ordered : {true, false}) {
          SCOPED_TRACE(target + " L " + std::to_string(labels) + " matrices " +
                       std::to_string(matrices) + " ordered " + std::to_string(ordered));
          ExpectPassesMatchReference(Model(120, labels, 3000, matrices, 7 * labels + matrices,
                                           /*locality=*/0, ordered));
        }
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

}  // namespace
}  // namespace ul::mrf

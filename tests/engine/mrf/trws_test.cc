// tests/engine/mrf/trws_test.cc
// TRW-S, loopy BP and ICM against brute-force minima on small random models with general
// matrices (costs in [0, 1), 2-4 labels, <= 10 nodes). Messages are float: the bound may exceed
// the optimum or drop by float rounding only, hence the 1e-4 slack (costs sum to < 40).
#include "engine/mrf/trws.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "engine/mrf/bp.h"
#include "engine/mrf/brute_force.h"
#include "engine/mrf/icm.h"
#include "engine/mrf/message_graph.h"
#include "engine/mrf/random_model.h"

namespace ul::mrf {
namespace {

constexpr double kSlack = 1e-4;

TEST(MrfTrws, ExactOnTrees) {
  for (uint64_t seed = 1; seed <= 60; ++seed) {
    const int L = 2 + int(seed % 3);
    const int N = 3 + int(seed % 8);
    const PairwiseModel model = MakeRandomModel({.num_nodes = N, .num_labels = L, .tree = true, .seed = seed});
    const SolveResult exact = SolveBruteForce(model).value();
    const SolveResult got = SolveTrws(model, {.max_iterations = 50}).value();
    SCOPED_TRACE(testing::Message() << "seed " << seed << " N " << N << " L " << L);
    EXPECT_NEAR(got.energy, exact.energy, kSlack);
    EXPECT_NEAR(got.lower_bound, exact.energy, kSlack);
    EXPECT_NEAR(model.Energy(got.labels), got.energy, 1e-9);
  }
}

TEST(MrfTrws, BoundBelowOptimumAndNonDecreasing) {
  double trws_sum = 0.0, bp_sum = 0.0;
  int trws_optimal = 0;
  const int kModels = 240;
  for (uint64_t seed = 1; seed <= kModels; ++seed) {
    const int L = 2 + int(seed % 3);
    const int N = 5 + int(seed % 6);
    const int E = N + int(seed % (N + 4));
    const PairwiseModel model =
        MakeRandomModel({.num_nodes = N, .num_labels = L, .num_edges = E, .seed = 1000 + seed});
    const SolveResult exact = SolveBruteForce(model).value();
    const SolveResult trws =
        SolveTrws(model, {.max_iterations = 60, .bound_tolerance = -1, .gap_tolerance = -1}).value();
    const SolveResult bp = SolveBp(model, {.max_iterations = 60}).value();
    SCOPED_TRACE(testing::Message() << "seed " << seed << " N " << N << " L " << L << " E " << E);
    ASSERT_EQ(trws.bound_history.size(), 60u);
    for (size_t k = 0; k < trws.bound_history.size(); ++k) {
      EXPECT_LE(trws.bound_history[k], exact.energy + kSlack) << "iteration " << k;
      if (k > 0) {
        EXPECT_GE(trws.bound_history[k], trws.bound_history[k - 1] - kSlack);
      }
    }
    EXPECT_GE(trws.energy, exact.energy - 1e-9);
    EXPECT_GE(bp.energy, exact.energy - 1e-9);
    trws_optimal += trws.energy <= exact.energy + 1e-6;
    trws_sum += trws.energy - exact.energy;
    bp_sum += bp.energy - exact.energy;
  }
  // On average TRW-S (with its default ICM polish of each labelling read off the messages) is
  // no worse than BP: measured 0.0028 vs 0.0040 mean excess; without the polish 0.0060.
  EXPECT_LE(trws_sum, bp_sum) << "mean excess TRW-S " << trws_sum / kModels << " BP "
                              << bp_sum / kModels;
  EXPECT_GE(trws_optimal, kModels * 3 / 4);
  std::printf("mean excess over the optimum, %d models: TRW-S %.5f, BP %.5f; TRW-S optimal in %d\n",
              kModels, trws_sum / kModels, bp_sum / kModels, trws_optimal);
  RecordProperty("trws_mean_excess", std::to_string(trws_sum / kModels));
  RecordProperty("bp_mean_excess", std::to_string(bp_sum / kModels));
}

TEST(MrfTrws, StopsOnGapWhenOptimal) {
  const PairwiseModel model = MakeRandomModel({.num_nodes = 8, .num_labels = 3, .tree = true, .seed = 7});
  const SolveResult got = SolveTrws(model, {.max_iterations = 100}).value();
  EXPECT_TRUE(got.converged);
  EXPECT_LT(got.iterations, 100);
}

TEST(MrfTrws, IsolatedNodesAndManyLabels) {
  // No edges: the unary argmin; L = 20 exercises the padded width 24.
  PairwiseModel model = MakeRandomModel({.num_nodes = 5, .num_labels = 20, .num_edges = 0, .seed = 3});
  const SolveResult got = SolveTrws(model).value();
  for (int i = 0; i < 5; ++i) {
    const auto u = model.unary(i);
    EXPECT_EQ(got.labels[i], internal::ArgMin(u.data(), 20));
  }
  EXPECT_NEAR(got.lower_bound, got.energy, 1e-5);
  // Wider than any fixed kernel (L = 40 -> P = 40) on a tree: still exact.
  const PairwiseModel wide = MakeRandomModel({.num_nodes = 4, .num_labels = 40, .tree = true, .seed = 4});
  const SolveResult w = SolveTrws(wide).value();
  const SolveResult b = SolveBp(wide, {.damping = 0.0}).value();
  EXPECT_NEAR(w.energy, b.energy, kSlack);  // both exact on trees
  EXPECT_NEAR(w.lower_bound, w.energy, kSlack);
}

TEST(MrfTrws, RejectsBadOptions) {
  const PairwiseModel model = MakeRandomModel({});
  EXPECT_EQ(SolveTrws(model, {.max_iterations = 0}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(SolveBp(model, {.damping = 1.0}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(SolveIcm(model, {.max_iterations = 1, .initial = {0, 1}}).status().code(),
            ErrorCode::kInvalidArgument);
  PairwiseModel nan_model(2, 2);
  nan_model.unary(1)[0] = std::nanf("");
  const auto r = SolveTrws(nan_model);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("node 1"), std::string::npos) << r.status().message();
}

TEST(MrfBp, ExactOnTreesWithoutDamping) {
  for (uint64_t seed = 1; seed <= 30; ++seed) {
    const PairwiseModel model = MakeRandomModel({.num_nodes = 8, .num_labels = 3, .tree = true, .seed = seed});
    const SolveResult exact = SolveBruteForce(model).value();
    const SolveResult bp = SolveBp(model, {.max_iterations = 20, .damping = 0.0}).value();
    EXPECT_NEAR(bp.energy, exact.energy, kSlack) << "seed " << seed;
  }
}

TEST(MrfIcm, NeverIncreasesAndIsLocalMinimum) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const PairwiseModel model =
        MakeRandomModel({.num_nodes = 9, .num_labels = 3, .num_edges = 16, .seed = seed});
    const SolveResult icm = SolveIcm(model).value();
    for (size_t k = 1; k < icm.energy_history.size(); ++k) {
      EXPECT_LE(icm.energy_history[k], icm.energy_history[k - 1] + 1e-9);
    }
    ASSERT_TRUE(icm.converged);
    std::vector<int> x = icm.labels;
    for (int i = 0; i < 9; ++i) {  // no single-node change improves a converged ICM result
      for (int k = 0; k < 3; ++k) {
        x[i] = k;
        EXPECT_GE(model.Energy(x), icm.energy - 1e-9);
      }
      x[i] = icm.labels[i];
    }
  }
}

TEST(MrfMessageGraph, MinConvolveMatchesReference) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uni(-1.0f, 1.0f);
  for (int L : {1, 2, 3, 7, 8, 9, 15, 16, 17, 24, 31, 33}) {
    const int P = internal::PaddedLabels(L);
    std::vector<float> h(P, 0.0f), M(size_t(L) * L), Mp(size_t(P) * P, 0.0f), want(L), got(P);
    for (int r = 0; r < L; ++r) h[r] = uni(rng);
    for (int r = 0; r < L; ++r) {
      for (int c = 0; c < L; ++c) Mp[size_t(r) * P + c] = M[size_t(r) * L + c] = uni(rng);
    }
    const float m_ref = internal::MinConvolveRef(h.data(), M.data(), L, want.data());
    const float m_got = internal::MinConvolve(h.data(), Mp.data(), L, P, got.data());
    EXPECT_EQ(m_ref, m_got) << "L " << L;
    for (int c = 0; c < L; ++c) EXPECT_EQ(want[c], got[c]) << "L " << L << " c " << c;
    for (int c = L; c < P; ++c) EXPECT_EQ(got[c], 0.0f);
  }
}

}  // namespace
}  // namespace ul::mrf

// tests/engine/mrf/patch_weights_test.cc
// The MRF's weighting by patch size (potentials.h PatchWeight, window_mrf.h
// WindowFrame::patch_weights: unaries times w_p, edges times min(w_a, w_b) rounded): exact
// weights and scale levels, weights of 1 build the paper's model exactly, bad weights are
// rejected, and on small random windows the built model's energy equals a plain reference
// written from the definition for every labelling, and on these tree-shaped windows TRW-S finds
// the brute-force optimum.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "engine/mrf/brute_force.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/window_mrf.h"
#include "tests/testing/mrf_testing.h"

namespace ul::mrf {
namespace {

TEST(MrfPatchWeight, WeightsAreRelativeToTheMeanAndNamesRoundTrip) {
  const std::vector<size_t> n = {1, 3};
  EXPECT_EQ(PatchWeights(PatchWeight::kUniform, n), (std::vector<float>{1.0f, 1.0f}));
  const std::vector<float> points = PatchWeights(PatchWeight::kPoints, n);
  EXPECT_FLOAT_EQ(points[0], 0.5f);
  EXPECT_FLOAT_EQ(points[1], 1.5f);
  const std::vector<size_t> squares = {1, 4, 16};  // sqrt: 1, 2, 4; mean 7/3
  const std::vector<float> sqrt_w = PatchWeights(PatchWeight::kSqrtPoints, squares);
  EXPECT_FLOAT_EQ(sqrt_w[0], 3.0f / 7.0f);
  EXPECT_FLOAT_EQ(sqrt_w[2], 12.0f / 7.0f);
  const std::vector<size_t> logs = {0, 9};  // log1p: 0, log 10
  const std::vector<float> log_w = PatchWeights(PatchWeight::kLogPoints, logs);
  EXPECT_FLOAT_EQ(log_w[0], 0.0f);
  EXPECT_FLOAT_EQ(log_w[1], 2.0f);
  EXPECT_TRUE(PatchWeights(PatchWeight::kPoints, {}).empty());
  EXPECT_EQ(PatchWeights(PatchWeight::kPoints, std::vector<size_t>{0, 0}),
            (std::vector<float>{1.0f, 1.0f}));  // nothing to weigh by
  EXPECT_EQ(AllPatchWeights().front(), PatchWeight::kUniform);
  EXPECT_EQ(AllPatchWeights().size(), 4u);
  for (PatchWeight w : AllPatchWeights()) EXPECT_EQ(ParsePatchWeight(PatchWeightName(w)), w);
  EXPECT_FALSE(ParsePatchWeight("potts").has_value());
}

TEST(MrfPatchWeight, PairScaleLevelsArePowersOfTheSmallerWeight) {
  EXPECT_EQ(PairScaleLevel(1.0f, 1.0f), 0);
  EXPECT_EQ(PairScaleOfLevel(0), 1.0f);
  EXPECT_EQ(PairScaleLevel(0.5f, 3.0f), -kPairScaleLevelsPerOctave);
  EXPECT_EQ(PairScaleLevel(8.0f, 4.0f), 2 * kPairScaleLevelsPerOctave);
  EXPECT_FLOAT_EQ(PairScaleOfLevel(-kPairScaleLevelsPerOctave), 0.5f);
  EXPECT_FLOAT_EQ(PairScaleOfLevel(PairScaleLevel(1.2f, 5.0f)), std::exp2(1.0f / 4.0f));  // 1.19
  EXPECT_EQ(PairScaleLevel(0.0f, 2.0f), kMinPairScaleLevel);
  EXPECT_EQ(PairScaleLevel(1e9f, 1e9f), kMaxPairScaleLevel);
  // Extreme weights clamp (an infinite one used to round to LONG_MIN, then the smallest level).
  EXPECT_EQ(WeightScaleLevel(std::numeric_limits<float>::infinity()), kMaxPairScaleLevel);
  EXPECT_EQ(WeightScaleLevel(std::numeric_limits<float>::max()), kMaxPairScaleLevel);
  EXPECT_EQ(WeightScaleLevel(std::numeric_limits<float>::denorm_min()), kMinPairScaleLevel);
  EXPECT_EQ(WeightScaleLevel(std::nanf("")), kMinPairScaleLevel);
  for (float a : {0.0f, 0.3f, 0.9f, 1.0f, 2.7f}) {
    for (float b : {0.1f, 1.0f, 1.1f, 40.0f}) {
      EXPECT_EQ(PairScaleLevel(a, b), WeightScaleLevel(std::min(a, b))) << a << " " << b;
    }
  }
}

TEST(MrfPatchWeight, WeightsOfOneBuildTheOldModelAndBadWeightsAreRejected) {
  const int K = 3;
  const std::vector<float> p = {0.7f, 0.2f, 0.1f, 0.3f, 0.3f, 0.4f};
  const std::vector<std::pair<int32_t, int32_t>> edges = {{0, 1}};
  const std::vector<float> ones = {1.0f, 1.0f};
  const std::vector<PatchLink> links = {{0, 1, 4}};
  const std::vector<WindowLinks> temporal = {{0, 1, links}};
  const WindowPotentials pot{std::vector<float>(9, 0.25f), TemporalPottsMatrix(K, 0.5f).value()};
  const std::vector<WindowFrame> plain = {{2, p, edges}, {2, p, edges}};
  const std::vector<WindowFrame> unit = {{2, p, edges, ones}, {2, p, edges, ones}};
  const WindowMrf a = BuildWindowMrf(plain, temporal, pot, K).value();
  const WindowMrf b = BuildWindowMrf(unit, temporal, pot, K).value();
  ASSERT_EQ(a.model.num_nodes(), b.model.num_nodes());
  EXPECT_EQ(a.model.num_matrices(), b.model.num_matrices());
  for (int32_t v = 0; v < a.model.num_nodes(); ++v) {
    const auto ua = a.model.unary(v), ub = b.model.unary(v);
    EXPECT_TRUE(std::equal(ua.begin(), ua.end(), ub.begin(), ub.end())) << v;
  }
  std::vector<int> x(4, 0);
  for (int code = 0; code < 81; ++code) {
    for (int i = 0, c = code; i < 4; ++i, c /= K) x[size_t(i)] = c % K;
    EXPECT_EQ(a.model.Energy(x), b.model.Energy(x));
  }
  EXPECT_EQ(SolveTrws(a.model).value().labels, SolveTrws(b.model).value().labels);

  for (const std::vector<float>& bad :
       {std::vector<float>{1.0f}, std::vector<float>{1.0f, -0.5f},
        std::vector<float>{1.0f, std::nanf("")}}) {
    const std::vector<WindowFrame> frames = {{2, p, edges, bad}, {2, p, edges}};
    const auto r = BuildWindowMrf(frames, temporal, pot, K);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("frame 0"), std::string::npos) << r.status().message();
  }
}

TEST(MrfPatchWeight, RandomWeightedWindowsMatchTheDefinitionAndTrwsSolvesTrees) {
  std::mt19937 rng(20261215);
  const int K = 3, n0 = 3, n1 = 4;
  for (int trial = 0; trial < 40; ++trial) {
    SCOPED_TRACE(trial);
    const PatchWeight weighting = AllPatchWeights()[size_t(trial) % AllPatchWeights().size()];
    const ul::testing::RandomWeightedWindow r =
        ul::testing::MakeRandomWeightedWindow(weighting, K, n0, n1, &rng);
    // Chains in each frame and one temporal link: a tree, which TRW-S solves exactly.
    const std::vector<std::pair<int32_t, int32_t>> e0 = {{0, 1}, {1, 2}},
                                                   e1 = {{0, 1}, {1, 2}, {2, 3}};
    const std::vector<PatchLink> links = {{int32_t(rng() % n0), int32_t(rng() % n1), 1}};
    const float lambda_s = 0.4f, lambda_t = 0.9f;
    const WindowPotentials pot{SpatialCostMatrix(r.co, lambda_s).value(),
                               TemporalPottsMatrix(K, lambda_t).value()};
    const std::vector<WindowFrame> frames = {{n0, r.p0, e0, r.w0()}, {n1, r.p1, e1, r.w1()}};
    const std::vector<WindowLinks> temporal = {{0, 1, links}};
    const WindowMrf mrf = BuildWindowMrf(frames, temporal, pot, K).value();

    // E(x) from the definition: eq. (20) unaries times w_p, eq. (21) spatial costs and the
    // Potts link, each edge (u, v) times min(w_u, w_v) rounded to a power of 2^(1/4).
    const auto reference = [&](const std::vector<int>& x) {
      double e = r.UnaryEnergy(x);
      for (auto [a, b] : e0) e += r.PairScale(a, b) * lambda_s * (1.0 - r.co.Phi(x[a], x[b]));
      for (auto [a, b] : e1) {
        e += r.PairScale(n0 + a, n0 + b) * lambda_s * (1.0 - r.co.Phi(x[n0 + a], x[n0 + b]));
      }
      const int u = links[0].earlier, v = n0 + links[0].later;
      if (x[u] != x[v]) e += r.PairScale(u, v) * lambda_t;
      return e;
    };
    ul::testing::ExpectTreeSolvedExactly(mrf.model, reference);  // 3^7 labellings
  }
}

}  // namespace
}  // namespace ul::mrf

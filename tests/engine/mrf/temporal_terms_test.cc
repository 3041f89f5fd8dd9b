// tests/engine/mrf/temporal_terms_test.cc
// The scaled temporal terms (potentials.h TemporalTerm, window_mrf.h WindowLinks::scales): exact
// scale values, and on small random windows the built model's energy against a plain reference
// energy written from the definition for every labelling, its brute-force minimum, and TRW-S's
// bound (<= the minimum) and labelling (>= it; loopy graphs with non-Potts spatial costs need
// not be solved exactly; on trees TRW-S is exact, so there it must find the minimum).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/mrf/brute_force.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/window_mrf.h"
#include "tests/testing/mrf_testing.h"

namespace ul::mrf {
namespace {

TEST(MrfTemporalTerm, ScalesAndNames) {
  EXPECT_FLOAT_EQ(LinkStrengthScale(6, 10, 20), 0.6f);
  EXPECT_FLOAT_EQ(LinkStrengthScale(30, 10, 20), 1.0f);  // clamped
  EXPECT_FLOAT_EQ(LinkStrengthScale(6, 0, 20), 0.0f);
  EXPECT_FLOAT_EQ(LinkOverlapScale(6, 10, 20), 0.3f);
  EXPECT_FLOAT_EQ(LinkOverlapScale(6, 10, 0), 0.0f);
  const std::vector<float> sure = {0.9f, 0.05f, 0.05f}, unsure = {0.4f, 0.35f, 0.25f};
  EXPECT_FLOAT_EQ(ConfidenceScale(sure, unsure), 0.6f);
  EXPECT_FLOAT_EQ(ConfidenceScale(sure, sure), 1.0f - 0.9f);
  EXPECT_NEAR(AgreementScale(sure, sure), 1.0f, 1e-6f);
  const std::vector<float> a = {1.0f, 0.0f, 0.0f}, b = {0.25f, 0.75f, 0.0f};
  EXPECT_FLOAT_EQ(AgreementScale(a, b), 0.5f);  // sqrt(1 * 0.25)
  EXPECT_FLOAT_EQ(AgreementScale(a, std::vector<float>{0.0f, 0.0f, 1.0f}), 0.0f);
  EXPECT_EQ(TemporalScaleStep(0.0f), 0);
  EXPECT_EQ(TemporalScaleStep(0.06f), 0);
  EXPECT_EQ(TemporalScaleStep(0.07f), 1);
  EXPECT_EQ(TemporalScaleStep(0.5f), kTemporalScaleSteps / 2);
  EXPECT_EQ(TemporalScaleStep(3.0f), kTemporalScaleSteps);
  EXPECT_EQ(TemporalScaleStep(std::nanf("")), 0);
  EXPECT_EQ(AllTemporalTerms().size(), 6u);
  EXPECT_EQ(AllTemporalTerms().front(), TemporalTerm::kPotts);
  for (TemporalTerm t : AllTemporalTerms()) {
    EXPECT_EQ(ParseTemporalTerm(TemporalTermName(t)), t);
  }
  EXPECT_FALSE(ParseTemporalTerm("uniform").has_value());
}

TEST(MrfTemporalTerm, ScaledLinksCostTheirShareAndZeroLinksAreLeftOut) {
  const int K = 2;
  const std::vector<float> p = {0.9f, 0.1f, 0.6f, 0.4f};
  const std::vector<WindowFrame> frames = {{2, p, {}}, {2, p, {}}};
  const std::vector<PatchLink> links = {{0, 0, 5}, {1, 1, 5}};
  const std::vector<float> scales = {0.5f, 0.01f};  // the second rounds to 0
  const WindowPotentials pot{{0, 0, 0, 0}, TemporalPottsMatrix(K, 2.0f).value()};
  const std::vector<WindowLinks> scaled = {{0, 1, links, scales}};
  const WindowMrf w = BuildWindowMrf(frames, scaled, pot, K).value();
  EXPECT_EQ(w.num_temporal_edges, 1u);
  // Labels (0, 0 | 1, 1): unary 0.1 + 0.4 + 0.9 + 0.6 = 2.0, link (0 -> 2) 0.5 * 2.
  EXPECT_NEAR(w.model.Energy(std::vector<int>{0, 0, 1, 1}), 3.0, 1e-6);
  const std::vector<WindowLinks> potts = {{0, 1, links}};
  const WindowMrf full = BuildWindowMrf(frames, potts, pot, K).value();
  EXPECT_EQ(full.num_temporal_edges, 2u);
  EXPECT_EQ(full.model.num_matrices(), 2u);  // spatial + Potts, as before scales existed
  EXPECT_NEAR(full.model.Energy(std::vector<int>{0, 0, 1, 1}), 2.0 + 2.0 + 2.0, 1e-6);
  const std::vector<float> ones = {1.0f, 1.0f};
  const std::vector<WindowLinks> unit = {{0, 1, links, ones}};
  EXPECT_NEAR(BuildWindowMrf(frames, unit, pot, K)->model.Energy(std::vector<int>{0, 0, 1, 1}),
              6.0, 1e-6);
  const std::vector<float> one_scale = {1.0f};
  const std::vector<WindowLinks> short_scales = {{0, 1, links, one_scale}};
  EXPECT_FALSE(BuildWindowMrf(frames, short_scales, pot, K).ok());
}

using ul::testing::RandomPosteriors;

TEST(MrfTemporalTerm, RandomScaledWindowsMatchTheDefinitionAndBruteForce) {
  std::mt19937 rng(20261215);
  const int K = 3;
  for (int trial = 0; trial < 25; ++trial) {
    SCOPED_TRACE(trial);
    const int n0 = 3, n1 = 4;
    const std::vector<float> p0 = RandomPosteriors(n0, K, &rng), p1 = RandomPosteriors(n1, K, &rng);
    const std::vector<std::pair<int32_t, int32_t>> e0 = {{0, 1}, {1, 2}}, e1 = {{0, 1}, {2, 3}, {1, 3}};
    std::vector<PatchLink> links;
    std::vector<float> scales;
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int a = 0; a < n0; ++a) {
      for (int b = 0; b < n1; ++b) {
        if (u(rng) < 0.4f) {
          links.push_back({a, b, 1});
          scales.push_back(u(rng));
        }
      }
    }
    const float lambda_s = 0.3f, lambda_t = 0.8f;
    LabelCooccurrence co(K);
    for (int k = 0; k < 20; ++k) co.AddEdge(int(rng() % K), int(rng() % K));
    const WindowPotentials pot{SpatialCostMatrix(co, lambda_s).value(),
                               TemporalPottsMatrix(K, lambda_t).value()};
    const std::vector<WindowFrame> frames = {{n0, p0, e0}, {n1, p1, e1}};
    const std::vector<WindowLinks> temporal = {{0, 1, links, scales}};
    const WindowMrf w = BuildWindowMrf(frames, temporal, pot, K).value();

    // E(x) from the definition: eq. (20) unaries, eq. (21) spatial costs, and each link's
    // lambda_t [x_a != x_b] times its scale rounded to 1 / kTemporalScaleSteps.
    const auto reference = [&](const std::vector<int>& x) {
      double e = 0;
      for (int i = 0; i < n0; ++i) e += 1.0 - p0[size_t(i) * K + x[i]];
      for (int i = 0; i < n1; ++i) e += 1.0 - p1[size_t(i) * K + x[n0 + i]];
      for (auto [a, b] : e0) e += lambda_s * (1.0 - co.Phi(x[a], x[b]));
      for (auto [a, b] : e1) e += lambda_s * (1.0 - co.Phi(x[n0 + a], x[n0 + b]));
      for (size_t l = 0; l < links.size(); ++l) {
        const double s = std::round(scales[l] * kTemporalScaleSteps) / kTemporalScaleSteps;
        if (x[links[l].earlier] != x[n0 + links[l].later]) e += s * lambda_t;
      }
      return e;
    };
    const double best = ul::testing::CheckEnergiesAndMinimise(w.model, reference);  // 3^7
    const SolveResult brute = SolveBruteForce(w.model).value();
    EXPECT_NEAR(brute.energy, best, 1e-5);
    const SolveResult trws = SolveTrws(w.model).value();
    EXPECT_LE(trws.lower_bound, best + 1e-4);
    EXPECT_GE(trws.energy, best - 1e-5);
    EXPECT_NEAR(w.model.Energy(trws.labels), trws.energy, 1e-5);
  }
}

TEST(MrfTemporalTerm, PullCapScalesOnlyPatchesOverTheirBudget) {
  // Unit weights: earlier patch 0 has three links (pull 3 > 1), so each costs a third.
  const std::vector<PatchLink> links = {{0, 0, 5}, {0, 1, 9}, {0, 2, 5}, {1, 3, 5}, {2, 4, 0}};
  const std::vector<float> unit = PullCapScales(links, {}, {}).value();
  ASSERT_EQ(unit.size(), links.size());
  for (int l = 0; l < 3; ++l) EXPECT_FLOAT_EQ(unit[size_t(l)], 1.0f / 3.0f);
  EXPECT_FLOAT_EQ(unit[3], 1.0f);  // within budget: the paper's Potts cost
  EXPECT_FLOAT_EQ(unit[4], 0.0f);  // no shared points
  // A heavy earlier patch 0 (w = 3) affords its three links to light patches (r = 1 each).
  const std::vector<float> earlier_w = {3.0f, 1.0f, 1.0f};
  const std::vector<float> later_w = {1.0f, 1.0f, 1.0f, 1.0f, 1.0f};
  const std::vector<float> heavy = PullCapScales(links, earlier_w, later_w).value();
  for (int l = 0; l < 4; ++l) EXPECT_FLOAT_EQ(heavy[size_t(l)], 1.0f);
  // Half weight at later patch 3: r = 0.5, its own budget 0.5: still 1.
  const std::vector<float> half_w = {1.0f, 1.0f, 1.0f, 0.5f, 1.0f};
  EXPECT_FLOAT_EQ(PullCapScales(links, earlier_w, half_w).value()[3], 1.0f);
  EXPECT_TRUE(PullCapScales({}, {}, {}).value().empty());
  const std::vector<float> two = {1.0f, 1.0f};
  const Status short_weights = PullCapScales(links, earlier_w, two).status();
  EXPECT_EQ(short_weights.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(short_weights.message().find("later patch 4"), std::string::npos)
      << short_weights.message();
  EXPECT_FALSE(PullCapScales(std::vector<PatchLink>{{-1, 0, 3}}, {}, {}).ok());

  // Random links and weights: each patch's links cost at most its weight together,
  // sum_e s_e min(w_a, w_b) <= w_p, and links between two patches within budget keep 1.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.1f, 3.0f);
  for (int trial = 0; trial < 200; ++trial) {
    const int n0 = 1 + int(rng() % 6), n1 = 1 + int(rng() % 6);
    std::vector<float> w0(static_cast<size_t>(n0)), w1(static_cast<size_t>(n1));
    for (float& x : w0) x = u(rng);
    for (float& x : w1) x = u(rng);
    std::vector<PatchLink> random;
    for (int a = 0; a < n0; ++a) {
      for (int b = 0; b < n1; ++b) {
        if (rng() % 3 == 0) random.push_back({a, b, int32_t(1 + rng() % 50)});
      }
    }
    const std::vector<float> s = PullCapScales(random, w0, w1).value();
    std::vector<double> cost0(static_cast<size_t>(n0), 0.0), cost1(static_cast<size_t>(n1), 0.0);
    std::vector<double> raw0(static_cast<size_t>(n0), 0.0), raw1(static_cast<size_t>(n1), 0.0);
    for (size_t l = 0; l < random.size(); ++l) {
      const auto [a, b, shared] = random[l];
      const double r = std::min(w0[size_t(a)], w1[size_t(b)]);
      cost0[size_t(a)] += s[l] * r;
      cost1[size_t(b)] += s[l] * r;
      raw0[size_t(a)] += r;
      raw1[size_t(b)] += r;
    }
    for (int a = 0; a < n0; ++a) EXPECT_LE(cost0[size_t(a)], w0[size_t(a)] * (1 + 1e-5));
    for (int b = 0; b < n1; ++b) EXPECT_LE(cost1[size_t(b)], w1[size_t(b)] * (1 + 1e-5));
    for (size_t l = 0; l < random.size(); ++l) {
      const auto [a, b, shared] = random[l];
      if (raw0[size_t(a)] <= w0[size_t(a)] && raw1[size_t(b)] <= w1[size_t(b)]) {
        EXPECT_FLOAT_EQ(s[l], 1.0f);
      }
    }
  }
}

TEST(MrfTemporalTerm, RandomPullCapWindowsMatchTheDefinitionAndTrwsSolvesTrees) {
  // Scales that depend on the link's neighbours (one-to-many links), under every patch
  // weighting.
  std::mt19937 rng(20261216);
  const int K = 3, n0 = 3, n1 = 4;
  for (int trial = 0; trial < 40; ++trial) {
    const ul::testing::RandomWeightedWindow r = ul::testing::MakeRandomWeightedWindow(
        AllPatchWeights()[size_t(trial) % AllPatchWeights().size()], K, n0, n1, &rng);
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    // A chain in the later frame and each earlier patch linked to one later patch: a tree with
    // one-to-many links (a later patch may hold several), which TRW-S solves exactly.
    const std::vector<std::pair<int32_t, int32_t>> e1 = {{0, 1}, {1, 2}, {2, 3}};
    std::vector<PatchLink> links;
    for (int a = 0; a < n0; ++a) {
      links.push_back({a, int32_t(rng() % n1), int32_t(1 + rng() % 60)});
    }
    const std::vector<float> scales = PullCapScales(links, r.w0(), r.w1()).value();
    const float lambda_s = 0.4f, lambda_t = 1.3f;
    const WindowPotentials pot{SpatialCostMatrix(r.co, lambda_s).value(),
                               TemporalPottsMatrix(K, lambda_t).value()};
    const std::vector<WindowFrame> frames = {{n0, r.p0, {}, r.w0()}, {n1, r.p1, e1, r.w1()}};
    const std::vector<WindowLinks> temporal = {{0, 1, links, scales}};
    const WindowMrf mrf = BuildWindowMrf(frames, temporal, pot, K).value();

    // E(x) from the definition: unaries times w_p; every edge (u, v) times min(w_u, w_v)
    // rounded to a power of 2^(1/4); a link's Potts cost also times min(1, w_p / R_p) over its
    // ends, R_p = sum of min(w_a, w_b) over p's links, rounded to 1 / kTemporalScaleSteps.
    const auto pull = [&](bool earlier, int32_t patch) {
      double total = 0;
      for (const PatchLink& l : links) {
        if ((earlier ? l.earlier : l.later) != patch) continue;
        total += std::min(r.w[size_t(l.earlier)], r.w[size_t(n0 + l.later)]);
      }
      return total;
    };
    const auto reference = [&](const std::vector<int>& x) {
      double e = r.UnaryEnergy(x);
      for (auto [a, b] : e1) {
        e += r.PairScale(n0 + a, n0 + b) * lambda_s * (1.0 - r.co.Phi(x[n0 + a], x[n0 + b]));
      }
      for (const PatchLink& l : links) {
        const double cap = std::min({1.0, r.w[size_t(l.earlier)] / pull(true, l.earlier),
                                     r.w[size_t(n0 + l.later)] / pull(false, l.later)});
        const double s = std::round(cap * kTemporalScaleSteps) / kTemporalScaleSteps;
        const int u = l.earlier, v = n0 + l.later;
        if (x[u] != x[v]) e += r.PairScale(u, v) * s * lambda_t;
      }
      return e;
    };
    ul::testing::ExpectTreeSolvedExactly(mrf.model, reference);  // 3^7 labellings
  }
}

}  // namespace
}  // namespace ul::mrf

// tests/engine/mrf/window_mrf_test.cc
// Window assembly and the potentials of eqs. (20)-(24): exact values on hand-made counts, node
// numbering frame by frame, and the errors for inconsistent inputs.
#include "engine/mrf/window_mrf.h"

#include <gtest/gtest.h>

#include "engine/mrf/potentials.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/uai.h"
#include "tests/testing/shared_data.h"

namespace ul::mrf {
namespace {

TEST(MrfPotentials, Equations20To24) {
  const std::vector<float> post = {0.7f, 0.2f, 0.1f};
  const auto unary = UnaryFromPosterior(post).value();
  EXPECT_FLOAT_EQ(unary[0], 0.3f);
  EXPECT_FLOAT_EQ(unary[2], 0.9f);
  LabelCooccurrence co(3);
  for (int k = 0; k < 6; ++k) co.AddEdge(0, 0);
  for (int k = 0; k < 2; ++k) co.AddEdge(0, 1);
  co.AddEdge(1, 2);
  // L_00 = 6, L_01 = 2, L_12 = 1; L_0 = 8, L_1 = 3, L_2 = 1.
  EXPECT_DOUBLE_EQ(co.Phi(0, 0), 6.0 / (8.0 + 8.0 - 6.0));
  EXPECT_DOUBLE_EQ(co.Phi(0, 1), 2.0 / (8.0 + 3.0 - 2.0));
  EXPECT_DOUBLE_EQ(co.Phi(2, 2), 0.0);
  EXPECT_DOUBLE_EQ(co.Phi(1, 2), 1.0 / 3.0);
  const auto spatial = SpatialCostMatrix(co, 2.0f).value();
  EXPECT_FLOAT_EQ(spatial[0], 2.0f * (1.0f - 0.6f));
  EXPECT_FLOAT_EQ(spatial[1], spatial[3]);  // symmetric
  const auto potts = TemporalPottsMatrix(3, 0.5f).value();
  EXPECT_EQ(potts[0], 0.0f);
  EXPECT_EQ(potts[1], 0.5f);
  const auto from = LabelCooccurrence::FromCounts(2, std::vector<double>{3, 1, 1, 0}).value();
  EXPECT_DOUBLE_EQ(from.Phi(0, 1), 1.0 / 4.0);
  EXPECT_FALSE(LabelCooccurrence::FromCounts(2, std::vector<double>{3, 1, 2, 0}).ok());
  EXPECT_FALSE(UnaryFromPosterior(std::vector<float>{0.5f, 0.6f}).ok());
  EXPECT_FALSE(UnaryFromPosterior(std::vector<float>{1.5f, -0.5f}).ok());
  EXPECT_FALSE(SpatialCostMatrix(co, -1.0f).ok());
}

TEST(MrfWindow, BuildsNodesEdgesAndPotentials) {
  const int K = 2;
  const std::vector<float> p0 = {0.9f, 0.1f, 0.6f, 0.4f};           // 2 patches
  const std::vector<float> p1 = {0.2f, 0.8f, 0.5f, 0.5f, 1.0f, 0.0f};  // 3 patches
  const std::vector<std::pair<int32_t, int32_t>> e0 = {{0, 1}, {1, 0}};  // duplicate
  const std::vector<std::pair<int32_t, int32_t>> e1 = {{0, 2}};
  const std::vector<WindowFrame> frames = {{2, p0, e0}, {3, p1, e1}};
  const std::vector<PatchLink> links = {{1, 0, 12}, {0, 2, 30}};
  const std::vector<WindowLinks> temporal = {{0, 1, links}};
  WindowPotentials pot{{0.0f, 1.0f, 1.0f, 0.0f}, TemporalPottsMatrix(K, 0.5f).value()};
  const WindowMrf w = BuildWindowMrf(frames, temporal, pot, K).value();
  EXPECT_EQ(w.model.num_nodes(), 5);
  EXPECT_EQ(w.frame_begin, (std::vector<int32_t>{0, 2, 5}));
  EXPECT_EQ(w.num_spatial_edges, 2u);
  EXPECT_EQ(w.num_temporal_edges, 2u);
  EXPECT_FLOAT_EQ(w.model.unary(w.node(1, 0))[1], 0.2f);
  // Labels (0, 0 | 1, 0, 0): unary 0.1 + 0.4 + 0.2 + 0.5 + 0 = 1.2, spatial (0,1): 0,
  // (2,4): 1, temporal (1 -> 2): 0.5, (0 -> 4): 0.
  EXPECT_NEAR(w.model.Energy(std::vector<int>{0, 0, 1, 0, 0}), 2.7, 1e-6);
  const auto dir = testing::MakeTempDir("window");
  ASSERT_TRUE(WriteWindowUai(w, dir / "w.uai").ok());
  const PairwiseModel back = ReadUai(dir / "w.uai").value();
  EXPECT_NEAR(back.Energy(std::vector<int>{0, 0, 1, 0, 0}), 2.7, 1e-5);
  EXPECT_NEAR(SolveTrws(back)->energy, SolveTrws(w.model)->energy, 1e-5);
  std::filesystem::remove_all(dir);
}

TEST(MrfWindow, RejectsInconsistentInput) {
  const std::vector<float> p0 = {0.9f, 0.1f};
  const std::vector<std::pair<int32_t, int32_t>> bad_edge = {{0, 3}};
  WindowPotentials pot{{0, 1, 1, 0}, {0, 1, 1, 0}};
  const std::vector<WindowFrame> frames = {{1, p0, bad_edge}};
  auto r = BuildWindowMrf(frames, {}, pot, 2);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("frame 0 spatial edge (0, 3)"), std::string::npos)
      << r.status().message();
  const std::vector<WindowFrame> wrong_size = {{2, p0, {}}};
  EXPECT_FALSE(BuildWindowMrf(wrong_size, {}, pot, 2).ok());
  const std::vector<PatchLink> links = {{0, 5, 3}};
  const std::vector<WindowFrame> two = {{1, p0, {}}, {1, p0, {}}};
  const std::vector<WindowLinks> temporal = {{0, 1, links}};
  EXPECT_FALSE(BuildWindowMrf(two, temporal, pot, 2).ok());
  const std::vector<WindowLinks> far = {{0, 4, {}}};
  EXPECT_FALSE(BuildWindowMrf(two, far, pot, 2).ok());
  const std::vector<float> not_a_distribution = {0.9f, 0.9f};
  const std::vector<WindowFrame> bad_post = {{1, not_a_distribution, {}}};
  r = BuildWindowMrf(bad_post, {}, pot, 2);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("frame 0, patch 0"), std::string::npos);
}

}  // namespace
}  // namespace ul::mrf

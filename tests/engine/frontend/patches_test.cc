// Tests patch building on a hand-made superpixel image: grouping by (segment, superpixel), the
// min_points drop count, that every point is in one patch or dropped, and the spatial edges
// (same superpixel or adjacent superpixels) against a brute-force pair check.
#include "engine/frontend/patches.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

namespace ul::frontend {
namespace {

Superpixels Quadrants(int w, int h) {
  // Four quadrants plus a separate strip at the right: labels 0..4 after relabelling.
  cv::Mat ids(h, w, CV_32S);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      ids.at<int32_t>(y, x) = x >= w - 4 ? 99 : (y < h / 2 ? 0 : 2) + (x < (w - 4) / 2 ? 0 : 1);
  return RelabelAndAdjacency(ids);
}

TEST(PatchesTest, GroupsDropsAndLinks) {
  const Superpixels sp = Quadrants(40, 20);
  ASSERT_EQ(sp.count, 5);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 39.99f), v(0.0f, 19.99f);
  std::uniform_int_distribution<int> seg(0, 3);
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3f> xyz;
  std::vector<int32_t> segment;
  for (int i = 0; i < 400; ++i) {
    px.emplace_back(u(rng), v(rng));
    xyz.emplace_back(px.back().x(), px.back().y(), 1.0f);
    segment.push_back(seg(rng));
  }
  // A lone point of segment 7: dropped.
  px.emplace_back(1.0f, 1.0f);
  xyz.emplace_back(1, 1, 1);
  segment.push_back(7);
  PatchConfig cfg;
  cfg.min_points = 5;
  auto res = BuildPatches(sp, px, xyz, segment, cfg);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  size_t in_patches = 0;
  for (size_t p = 0; p < res->patches.size(); ++p) {
    const Patch& patch = res->patches[p];
    EXPECT_GE(patch.points.size(), 5u);
    EXPECT_EQ(patch.pixel_support, sp.size_px[patch.superpixel]);
    Eigen::Vector2f c = Eigen::Vector2f::Zero();
    for (const uint32_t i : patch.points) {
      EXPECT_EQ(res->patch_of_point[i], static_cast<int>(p));
      EXPECT_EQ(segment[i], patch.plane_segment);
      EXPECT_EQ(sp.labels.at<int32_t>(static_cast<int>(px[i].y()), static_cast<int>(px[i].x())),
                patch.superpixel);
      c += px[i];
    }
    EXPECT_TRUE(std::is_sorted(patch.points.begin(), patch.points.end()));
    EXPECT_TRUE(patch.centroid_px.isApprox(c / static_cast<float>(patch.points.size()), 1e-4f));
    in_patches += patch.points.size();
  }
  EXPECT_EQ(in_patches + res->dropped_small_patch, px.size());
  EXPECT_GE(res->dropped_small_patch, 1u);
  EXPECT_EQ(res->patch_of_point.back(), -1);

  std::set<std::pair<int, int>> adjacent(sp.adjacency.begin(), sp.adjacency.end());
  std::vector<std::pair<int, int>> want;
  for (int i = 0; i < static_cast<int>(res->patches.size()); ++i) {
    for (int j = i + 1; j < static_cast<int>(res->patches.size()); ++j) {
      const int s = res->patches[i].superpixel, t = res->patches[j].superpixel;
      if (s == t || adjacent.count({std::min(s, t), std::max(s, t)})) want.emplace_back(i, j);
    }
  }
  EXPECT_EQ(res->edges, want);
  // Raster-order labels: 0 top-left, 1 top-right, 2 the strip, 3 bottom-left, 4 bottom-right.
  // Top-left and bottom-right touch only at a corner, which counts (8-neighbourhood); top-left
  // and the strip do not touch.
  EXPECT_TRUE(adjacent.count({0, 4}));
  EXPECT_FALSE(adjacent.count({0, 2}));
}

TEST(PatchesTest, BadInputIsAnError) {
  const Superpixels sp = Quadrants(40, 20);
  const std::vector<Eigen::Vector2f> px = {{45.0f, 1.0f}};
  const std::vector<Eigen::Vector3f> xyz = {{0, 0, 1}};
  const std::vector<int32_t> seg = {0};
  auto res = BuildPatches(sp, px, xyz, seg, PatchConfig());
  EXPECT_EQ(res.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(res.status().message().find("point 0"), std::string::npos);
  EXPECT_FALSE(BuildPatches(sp, px, {}, seg, PatchConfig()).ok());
  auto empty = BuildPatches(sp, {}, {}, {}, PatchConfig());
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->patches.empty());
  EXPECT_TRUE(empty->edges.empty());
}

// The counting sort against std::sort on random pairs, duplicates and unordered members
// included (BuildPatches relies on it for PatchResult::edges).
TEST(PatchesTest, SortEdgesByCountingMatchesStdSort) {
  std::mt19937 rng(11);
  for (const int num_nodes : {1, 2, 7, 50, 600}) {
    for (const size_t n : {size_t{0}, size_t{1}, size_t{5}, size_t{1000}, size_t{30000}}) {
      std::uniform_int_distribution<int> node(0, num_nodes - 1);
      std::vector<std::pair<int, int>> edges(n);
      for (auto& e : edges) e = {node(rng), node(rng)};
      std::vector<std::pair<int, int>> want = edges;
      std::sort(want.begin(), want.end());
      ASSERT_TRUE(SortEdgesByCounting(&edges, num_nodes).ok());
      EXPECT_EQ(edges, want) << "num_nodes " << num_nodes << ", " << n << " edges";
    }
  }
  std::vector<std::pair<int, int>> bad = {{0, 1}, {2, 3}};
  const Status st = SortEdgesByCounting(&bad, 3);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("edge 1 (2, 3)"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace ul::frontend

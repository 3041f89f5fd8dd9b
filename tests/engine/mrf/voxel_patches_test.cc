// tests/engine/mrf/voxel_patches_test.cc
// The voxel stand-in patches (mrf/voxel_patches.h) against a plain reference on random clouds:
// the same patches (sizes, ids in first-point order) and the same 26-neighbour edges; and
// points that are not finite or lie far beyond the key range (1e30 m, the reader fuzz test's
// kind of damaged return) fall in no voxel and leave the other points' patches as they were.
#include "engine/mrf/voxel_patches.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <tuple>
#include <vector>

namespace ul::mrf {
namespace {

using Cell = std::tuple<int64_t, int64_t, int64_t>;

// The definition: cells from floor(coordinate / voxel) in double, patches numbered by the
// first point of each cell with at least min_points points, edges between patch cells whose
// coordinates differ by at most 1 on every axis. Only for finite points near the origin.
VoxelPatches VoxelPatchesRef(const std::vector<io::LidarPoint>& points, const std::vector<uint8_t>& in_view,
                             float voxel_m, int min_points) {
  std::map<Cell, std::vector<size_t>> members;
  std::vector<Cell> order;
  for (size_t k = 0; k < points.size(); ++k) {
    if (!in_view[k]) continue;
    const Cell c{int64_t(std::floor(points[k].x / voxel_m)), int64_t(std::floor(points[k].y / voxel_m)),
                 int64_t(std::floor(points[k].z / voxel_m))};
    if (members[c].empty()) order.push_back(c);
    members[c].push_back(k);
  }
  VoxelPatches out;
  out.patch_of_point.assign(points.size(), -1);
  std::map<Cell, int32_t> patch_of_cell;
  for (const Cell& c : order) {
    if (int(members[c].size()) < min_points) continue;
    const int32_t p = out.num_patches();
    patch_of_cell[c] = p;
    out.patch_size.push_back(int32_t(members[c].size()));
    for (size_t k : members[c]) out.patch_of_point[k] = p;
  }
  for (const auto& [a, p] : patch_of_cell) {
    for (const auto& [b, q] : patch_of_cell) {
      const bool adjacent = std::abs(std::get<0>(a) - std::get<0>(b)) <= 1 &&
                            std::abs(std::get<1>(a) - std::get<1>(b)) <= 1 &&
                            std::abs(std::get<2>(a) - std::get<2>(b)) <= 1;
      if (adjacent && q > p) out.spatial_edges.emplace_back(p, q);
    }
  }
  std::sort(out.spatial_edges.begin(), out.spatial_edges.end());
  return out;
}

std::vector<io::LidarPoint> RandomCloud(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(-8.0f, 8.0f), z(-2.0f, 2.0f);
  std::vector<io::LidarPoint> points(n);
  for (auto& p : points) p = {xy(rng), xy(rng), z(rng), 0.5f};
  return points;
}

void ExpectSame(const VoxelPatches& want, const VoxelPatches& got) {
  EXPECT_EQ(want.patch_of_point, got.patch_of_point);
  EXPECT_EQ(want.patch_size, got.patch_size);
  EXPECT_EQ(want.spatial_edges, got.spatial_edges);
}

TEST(VoxelPatchesTest, MatchesTheReferenceOnRandomClouds) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE(seed);
    const auto points = RandomCloud(5000, seed);
    std::vector<uint8_t> in_view(points.size());
    for (size_t k = 0; k < in_view.size(); ++k) in_view[k] = (k * 7 + seed) % 5 != 0;
    for (float voxel_m : {2.0f, 1.0f, 0.7f}) {
      const VoxelPatches got = MakeVoxelPatches(points, in_view, voxel_m, 3);
      ExpectSame(VoxelPatchesRef(points, in_view, voxel_m, 3), got);
      EXPECT_GT(got.num_patches(), 10);
      EXPECT_FALSE(got.spatial_edges.empty());
    }
  }
}

TEST(VoxelPatchesTest, NonFiniteAndFarPointsFallInNoVoxel) {
  const auto cloud = RandomCloud(3000, 7);
  const std::vector<uint8_t> all(cloud.size(), 1);
  const VoxelPatches clean = MakeVoxelPatches(cloud, all);
  ASSERT_GT(clean.num_patches(), 10);
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float bad[] = {std::nanf(""), kInf, -kInf, 1e30f, -1e30f, 9e31f, 4.2e6f};  // 4.2e6 m: 2.1e6 voxels
  // Each bad value on each axis, interleaved with the clean points and in several copies (so a
  // bad voxel would reach min_points).
  std::vector<io::LidarPoint> points;
  std::vector<size_t> clean_index;
  for (size_t k = 0; k < cloud.size(); ++k) {
    clean_index.push_back(points.size());
    points.push_back(cloud[k]);
    if (k % 100 == 0) {
      for (float v : bad) {
        for (int axis = 0; axis < 3; ++axis) {
          io::LidarPoint p = cloud[k];
          (axis == 0 ? p.x : axis == 1 ? p.y : p.z) = v;
          for (int copy = 0; copy < 12; ++copy) points.push_back(p);
        }
      }
    }
  }
  const VoxelPatches got = MakeVoxelPatches(points, std::vector<uint8_t>(points.size(), 1));
  EXPECT_EQ(got.patch_size, clean.patch_size);
  EXPECT_EQ(got.spatial_edges, clean.spatial_edges);
  std::vector<int32_t> of_clean;
  for (size_t k : clean_index) of_clean.push_back(got.patch_of_point[k]);
  EXPECT_EQ(of_clean, clean.patch_of_point);
  std::set<size_t> is_clean(clean_index.begin(), clean_index.end());
  for (size_t k = 0; k < points.size(); ++k) {
    if (!is_clean.count(k)) {
      EXPECT_EQ(got.patch_of_point[k], -1) << k;
    }
  }
}

}  // namespace
}  // namespace ul::mrf

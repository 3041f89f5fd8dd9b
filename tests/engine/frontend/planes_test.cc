// Tests the Weingarten-style plane segmentation on synthetic boxes with known faces: 1 cm noise
// and 30% outliers (points pushed off their face by up to 30 cm), normals within 2 degrees of
// the truth. Degenerate clouds (empty, tiny, collinear, coincident) must give finite results.
#include "engine/frontend/planes.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace ul::frontend {
namespace {

struct Box {
  std::vector<Eigen::Vector3f> points;
  std::vector<int> face;     // -1 for outliers
  Eigen::Vector3f normals[6];
};

// Axis-aligned box faces (sx, sy, sz metres) rotated by R and moved by t; `density` points/m^2.
Box MakeBox(const Eigen::Vector3f& size, const Eigen::Matrix3f& R, const Eigen::Vector3f& t,
            float density, float noise_m, float outlier_share, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f), off(-0.3f, 0.3f);
  std::normal_distribution<float> gauss(0.0f, noise_m);
  Box box;
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    const float side = (f % 2) ? 1.0f : -1.0f;
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    n[axis] = side;
    box.normals[f] = R * n;
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const int count = static_cast<int>(density * size[u] * size[v]);
    for (int i = 0; i < count; ++i) {
      Eigen::Vector3f p;
      p[axis] = side * size[axis] / 2;
      p[u] = (uni(rng) - 0.5f) * size[u];
      p[v] = (uni(rng) - 0.5f) * size[v];
      const bool outlier = uni(rng) < outlier_share;
      p[axis] += outlier ? off(rng) : gauss(rng);
      box.points.push_back(R * p + t);
      box.face.push_back(outlier ? -1 : f);
    }
  }
  return box;
}

float AngleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::min(1.0f, std::abs(a.normalized().dot(b.normalized())))) * 180.0f / M_PI;
}

void ExpectFinite(const PlaneResult& r, size_t n) {
  ASSERT_EQ(r.segment.size(), n);
  ASSERT_EQ(r.normal.size(), n);
  for (size_t i = 0; i < n; ++i) {
    ASSERT_TRUE(r.normal[i].allFinite()) << "point " << i;
    ASSERT_GE(r.segment[i], 0);
    ASSERT_LT(r.segment[i], static_cast<int>(r.segments.size()));
    if (r.normal_valid[i]) {
      EXPECT_NEAR(r.normal[i].norm(), 1.0f, 1e-4f);
    } else {
      EXPECT_EQ(r.normal[i].norm(), 0.0f);
    }
  }
  for (const auto& s : r.segments) ASSERT_TRUE(s.normal.allFinite());
}

TEST(PlanesTest, RecoversNoisyBoxFacesWithOutliers) {
  const Eigen::Matrix3f R =
      (Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitZ()) * Eigen::AngleAxisf(0.2f, Eigen::Vector3f::UnitX()))
          .toRotationMatrix();
  for (uint32_t seed : {1u, 2u}) {
    const Box box = MakeBox({10.0f, 8.0f, 5.0f}, R, {2.0f, -1.0f, 12.0f}, 150.0f, 0.01f, 0.3f, seed);
    auto res = SegmentPlanes(box.points, PlaneConfig());
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    ExpectFinite(*res, box.points.size());
    for (int f = 0; f < 6; ++f) {
      // Per face: most inlier points lie in planar cells whose normal is within 2 degrees. Cells
      // straddling two faces are rightly non-planar; with 0.75 m cells on these faces they hold
      // about a fifth of the points.
      int total = 0, good = 0;
      std::vector<int> votes(res->segments.size(), 0);
      for (size_t i = 0; i < box.points.size(); ++i) {
        if (box.face[i] != f) continue;
        ++total;
        if (res->segments[res->segment[i]].planar && AngleDeg(res->normal[i], box.normals[f]) < 2.0f) ++good;
        ++votes[res->segment[i]];
      }
      EXPECT_GT(good, 0.7 * total) << "face " << f << ": " << good << " of " << total;
      // The face's main segment is one plane (the cells merged) with the right normal.
      const int main = static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
      EXPECT_TRUE(res->segments[main].planar);
      EXPECT_LT(AngleDeg(res->segments[main].normal, box.normals[f]), 2.0f) << "face " << f;
      EXPECT_GT(votes[main], 0.6 * total) << "face " << f << " is split";
    }
    EXPECT_GT(res->num_planar_cells, res->num_cells / 2);
  }
}

TEST(PlanesTest, DeterministicForASeed) {
  const Box box = MakeBox({3.0f, 2.0f, 2.0f}, Eigen::Matrix3f::Identity(), {0, 0, 5}, 300.0f, 0.01f, 0.3f, 9);
  auto a = SegmentPlanes(box.points, PlaneConfig());
  auto b = SegmentPlanes(box.points, PlaneConfig());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->segment, b->segment);
  for (size_t i = 0; i < box.points.size(); ++i) ASSERT_EQ(a->normal[i], b->normal[i]);
}

TEST(PlanesTest, DegenerateCloudsGiveFiniteResults) {
  const PlaneConfig cfg;
  std::vector<std::vector<Eigen::Vector3f>> clouds;
  clouds.push_back({});
  clouds.push_back({Eigen::Vector3f(1, 2, 3)});
  clouds.push_back({Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(1.1f, 2, 3)});
  std::vector<Eigen::Vector3f> line, same, thin;
  for (int i = 0; i < 200; ++i) line.emplace_back(0.01f * i, 0.02f * i, 5.0f);  // collinear
  for (int i = 0; i < 500; ++i) same.emplace_back(3.0f, -1.0f, 7.0f);           // coincident
  for (int i = 0; i < 50; ++i) thin.emplace_back(0.3f, 0.3f, 0.01f * (i % 2));  // two points, many copies
  clouds.push_back(line);
  clouds.push_back(same);
  clouds.push_back(thin);
  for (size_t c = 0; c < clouds.size(); ++c) {
    SCOPED_TRACE(::testing::Message() << "cloud " << c);
    auto res = SegmentPlanes(clouds[c], cfg);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    ExpectFinite(*res, clouds[c].size());
  }
  auto coincident = SegmentPlanes(same, cfg);
  ASSERT_TRUE(coincident.ok());
  EXPECT_EQ(coincident->num_planar_cells, 0);
  EXPECT_EQ(coincident->normal_valid[0], 0);
}

TEST(PlanesTest, BadInputIsAnError) {
  std::vector<Eigen::Vector3f> pts = {{0, 0, 1}, {0, NAN, 1}};
  auto res = SegmentPlanes(pts, PlaneConfig());
  EXPECT_EQ(res.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(res.status().message().find("point 1"), std::string::npos);
  PlaneConfig cfg;
  cfg.cell_size_m = 0;
  EXPECT_FALSE(SegmentPlanes({}, cfg).ok());
  // Points kilometres apart span too many cells.
  cfg = PlaneConfig();
  cfg.cell_size_m = 1e-4f;
  std::vector<Eigen::Vector3f> far = {{0, 0, 0}, {900.0f, 900.0f, 900.0f}};
  EXPECT_FALSE(SegmentPlanes(far, cfg).ok());
}

TEST(PlanesTest, PointsBeyondTheGridRangeGoToItsBorder) {
  // A plane of points, and damaged returns far out (9e31 m on one axis, as the reader fuzz test
  // makes them; once an overflowing cast that passed the cell-count test and shifted a radix key
  // by 68 bits): the plane is found as without them, and every point keeps a segment.
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) pts.emplace_back(0.1f * i, 0.1f * j, 5.0f);
  }
  const auto clean = SegmentPlanes(pts, PlaneConfig());
  ASSERT_TRUE(clean.ok()) << clean.status().ToString();
  std::vector<Eigen::Vector3f> damaged = pts;
  damaged.emplace_back(0.5f, 0.5f, 9e31f);
  damaged.emplace_back(-3e38f, 1.0f, 1.0f);
  const auto res = SegmentPlanes(damaged, PlaneConfig());
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  ASSERT_EQ(res->segment.size(), damaged.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(res->segment[i], clean->segment[i]) << i;
    EXPECT_EQ(res->normal[i], clean->normal[i]) << i;
  }
  for (const Eigen::Vector3f& n : res->normal) EXPECT_TRUE(n.allFinite());
}

}  // namespace
}  // namespace ul::frontend

// tests/engine/mrf/temporal_links_test.cc
// Temporal links on constructed geometry: a tiny ring-ordered scan generator (32 beams, 0.4 deg
// azimuth steps, KITTI-like ring-by-ring order) casts rays at a ground plane and boxes with
// exact poses. Patches are (object, 3 m cell of the frame's own lidar frame), so patch borders
// move between frames as a real segmentation's would, but every patch has one true object.
#include "engine/mrf/temporal_links.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <thread>
#include <tuple>

#include "engine/io/kitti.h"
#include "engine/mrf/voxel_patches.h"
#include "tests/testing/shared_data.h"

namespace ul::mrf {
namespace {

struct Box {
  Eigen::Vector3d lo, hi;
};

// World: ground z = 0 (object 0), boxes are objects 1.. . Sensor 1.7 m above the ground.
struct World {
  std::vector<Box> boxes;
};

// Ray/AABB slab test; returns the entry distance or -1.
double HitBox(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t0 = 0.0, t1 = 1e9;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < b.lo[k] || o[k] > b.hi[k]) return -1;
      continue;
    }
    double a = (b.lo[k] - o[k]) / d[k], c = (b.hi[k] - o[k]) / d[k];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
  }
  return t0 <= t1 && t0 > 1e-6 ? t0 : -1;
}

// Kitti-like lidar -> cam0 (x forward -> z forward, y left -> -x, z up -> -y).
Eigen::Matrix4d TCam0Lidar() {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T.topRightCorner<3, 1>() << 0.0, -0.08, -0.27;
  return T;
}

struct Frame {
  std::vector<io::LidarPoint> points;
  std::vector<int32_t> object;  // per point
  std::vector<int32_t> patch;   // per point
  std::vector<int32_t> patch_object;
  Eigen::Matrix4d T_world_lidar;
  Eigen::Matrix4d T_world_cam0;
};

Frame Scan(const World& world, double x, double y, double yaw_rad) {
  Frame f;
  f.T_world_lidar = Eigen::Matrix4d::Identity();
  f.T_world_lidar.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f.T_world_lidar.topRightCorner<3, 1>() << x, y, 1.7;
  f.T_world_cam0 = f.T_world_lidar * TCam0Lidar().inverse();
  const Eigen::Matrix3d R = f.T_world_lidar.topLeftCorner<3, 3>();
  const Eigen::Vector3d o = f.T_world_lidar.topRightCorner<3, 1>();
  constexpr int kRings = 32, kSteps = 900;
  for (int r = 0; r < kRings; ++r) {
    const double elev = (2.0 - 26.8 * r / (kRings - 1)) * M_PI / 180.0;
    for (int s = 0; s < kSteps; ++s) {
      const double az = M_PI - 2.0 * M_PI * (s + 0.5) / kSteps;  // turning clockwise from the back
      const Eigen::Vector3d dl(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az),
                               std::sin(elev));
      const Eigen::Vector3d dw = R * dl;
      double best = dw.z() < -1e-9 ? -o.z() / dw.z() : 1e9;
      int obj = best < 1e9 ? 0 : -1;
      for (size_t b = 0; b < world.boxes.size(); ++b) {
        const double t = HitBox(world.boxes[b], o, dw);
        if (t > 0 && t < best) best = t, obj = int(b) + 1;
      }
      if (obj < 0 || best > 60.0) continue;
      const Eigen::Vector3d p = best * dl;
      f.points.push_back({float(p.x()), float(p.y()), float(p.z()), 0.5f});
      f.object.push_back(obj);
    }
  }
  std::map<std::tuple<int, int, int, int>, int32_t> ids;
  std::map<int32_t, int> size;
  std::vector<int32_t> raw(f.points.size());
  for (size_t k = 0; k < f.points.size(); ++k) {
    const auto key = std::make_tuple(f.object[k], int(std::floor(f.points[k].x / 3.0)),
                                     int(std::floor(f.points[k].y / 3.0)),
                                     int(std::floor(f.points[k].z / 3.0)));
    auto [it, inserted] = ids.try_emplace(key, int32_t(ids.size()));
    raw[k] = it->second;
    ++size[it->second];
  }
  std::map<int32_t, int32_t> compact;
  f.patch.assign(f.points.size(), -1);
  for (size_t k = 0; k < f.points.size(); ++k) {
    if (size[raw[k]] < 8) continue;
    auto [it, inserted] = compact.try_emplace(raw[k], int32_t(compact.size()));
    if (inserted) f.patch_object.push_back(f.object[k]);
    f.patch[k] = it->second;
  }
  return f;
}

LinkFrame AsLink(const Frame& f, const Eigen::Matrix4d& T_world_cam0) {
  return {f.points, f.patch, T_world_cam0, TCam0Lidar()};
}

World Street() {
  World w;
  w.boxes.push_back({{-30, 8, 0}, {60, 9, 6}});      // wall on the left
  w.boxes.push_back({{-30, -10, 0}, {60, -9, 8}});   // wall on the right
  w.boxes.push_back({{10, 3, 0}, {14.5, 5, 1.5}});   // a parked car
  w.boxes.push_back({{18, -6, 0}, {22.5, -4, 1.6}}); // another
  w.boxes.push_back({{30, -1, 0}, {31, 1, 3}});      // a kiosk ahead
  return w;
}

double Precision(const std::vector<PatchLink>& links, const Frame& a, const Frame& b) {
  if (links.empty()) return 0.0;
  int good = 0;
  for (const auto& l : links) good += a.patch_object[l.earlier] == b.patch_object[l.later];
  return double(good) / double(links.size());
}

TEST(MrfTemporalLinks, RingsOfGeneratedScan) {
  const Frame f = Scan(Street(), 0, 0, 0);
  const auto rings = FindRings(f.points);
  EXPECT_EQ(rings.size(), 33u);  // 32 rings, every beam hits something in this street
  EXPECT_EQ(rings.back(), f.points.size());
}

TEST(MrfTemporalLinks, LinksJoinTheSameObjectWithExactPoses) {
  const World w = Street();
  const Frame a = Scan(w, 0, 0, 0);
  const Frame b = Scan(w, 1.2, 0.1, 0.03);  // 1.2 m on, slight turn
  auto scene = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  EXPECT_GT(scene->num_triangles(), 1000u);
  LinkStats stats;
  const auto links = LinkPatches(*scene, AsLink(b, b.T_world_cam0), {}, &stats).value();
  ASSERT_GE(links.size(), 30u);
  const double precision = Precision(links, a, b);
  EXPECT_GE(precision, 0.95);
  EXPECT_GT(stats.landed, stats.rays * 8 / 10);
  RecordProperty("precision_exact_poses", std::to_string(precision));
  // The 20% rule: every link carries more than a fifth of the smaller patch.
  for (const auto& l : links) {
    int later_size = 0;
    for (int32_t p : b.patch) later_size += p == l.later;
    EXPECT_GT(double(l.shared_points), 0.2 * std::min(scene->patch_size(l.earlier), later_size));
  }
}

TEST(MrfTemporalLinks, PrecisionUnderPoseNoise) {
  const World w = Street();
  const Frame a = Scan(w, 0, 0, 0);
  const Frame b = Scan(w, 1.2, 0.1, 0.03);
  auto scene = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  std::mt19937 rng(11);
  for (const double sigma_m : {0.0, 0.05, 0.1, 0.2, 0.4}) {
    const double sigma_rad = sigma_m * 0.05;  // 0.05 m with 0.14 deg, ...
    double sum = 0.0;
    const int kTrials = 4;
    for (int t = 0; t < kTrials; ++t) {
      std::normal_distribution<double> n(0.0, 1.0);
      Eigen::Matrix4d noise = Eigen::Matrix4d::Identity();
      noise.topLeftCorner<3, 3>() =
          (Eigen::AngleAxisd(sigma_rad * n(rng), Eigen::Vector3d::UnitZ()) *
           Eigen::AngleAxisd(sigma_rad * n(rng), Eigen::Vector3d::UnitY()))
              .toRotationMatrix();
      noise.topRightCorner<3, 1>() << sigma_m * n(rng), sigma_m * n(rng), sigma_m * n(rng);
      const auto links =
          LinkPatches(*scene, AsLink(b, noise * b.T_world_cam0)).value();
      sum += Precision(links, a, b);
    }
    const double precision = sum / kTrials;
    std::printf("pose noise %.2f m, %.2f deg: link precision %.3f\n", sigma_m,
                sigma_rad * 180 / M_PI, precision);
    RecordProperty("precision_noise_" + std::to_string(int(sigma_m * 100)) + "cm",
                   std::to_string(precision));
    if (sigma_m <= 0.1) {
      EXPECT_GE(precision, 0.9) << "noise " << sigma_m;
    }
  }
}

TEST(MrfTemporalLinks, PointHiddenBehindWallIsNotLinked) {
  World w;
  w.boxes.push_back({{10, -6, 0}, {10.3, 2, 4.7}});    // wall (object 1)
  w.boxes.push_back({{14, -4, 0}, {16.5, -2, 1.5}});   // car behind it from the origin (2)
  const Frame a = Scan(w, 0, 0, 0);
  const Frame b = Scan(w, 8, -10, 0);  // from here the car is in plain view
  for (int32_t o : a.object) ASSERT_NE(o, 2) << "the car must be hidden from frame a";
  int car_points_b = 0;
  for (int32_t o : b.object) car_points_b += o == 2;
  ASSERT_GT(car_points_b, 50);
  auto scene = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  LinkStats stats;
  const auto links = LinkPatches(*scene, AsLink(b, b.T_world_cam0), {}, &stats).value();
  EXPECT_GE(stats.occluded, size_t(car_points_b) * 9 / 10);
  for (const auto& l : links) {
    EXPECT_NE(b.patch_object[l.later], 2) << "car patch " << l.later << " linked to patch "
                                          << l.earlier << " (object "
                                          << a.patch_object[l.earlier] << ")";
  }
}

// The largest azimuth gap by pigeonholes against sorting: random sets, clusters, duplicates and
// equal gaps (ties go to the first, as the sorted scan gives them).
TEST(MrfTemporalLinks, LargestAzimuthGapMatchesSortedScan) {
  std::mt19937 rng(5);
  std::vector<std::pair<float, float>> buckets;
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 1 + int(rng() % 300);
    std::uniform_real_distribution<float> uni(-float(M_PI) + 1e-6f, float(M_PI));
    std::vector<float> az;
    const int kind = trial % 4;
    for (int k = 0; k < n; ++k) {
      if (kind == 0) az.push_back(uni(rng));
      if (kind == 1) az.push_back(0.3f * uni(rng) + (k % 2 ? 2.0f : -1.0f));  // two clusters
      if (kind == 2) az.push_back(float(int(rng() % 12)) * 0.5f - 2.75f);      // duplicates, ties
      if (kind == 3) az.push_back(-1.0f + 0.01f * float(k));                  // equal steps
    }
    for (float& a : az) a = std::remainder(a, 2.0f * float(M_PI));
    const auto want = internal::LargestAzimuthGapRef(az);
    const auto got = internal::LargestAzimuthGap(az, &buckets);
    SCOPED_TRACE(::testing::Message() << "trial " << trial << " n " << n);
    EXPECT_EQ(want.gap, got.gap);
    EXPECT_EQ(want.gap_end, got.gap_end);
  }
}

// The core mesh (the directions near the patch points) against one whole mesh: every ray, in
// the core or outside it, alone or in packets, gets the same hit; the whole mesh is built only
// once a ray outside the core is cast.
// Patches only ahead (|azimuth| < 0.6) and on the upper rings (elevation > -12 deg), as a
// camera's view would give them: the core mesh is then a part of the whole.
void KeepPatchesAhead(Frame* f) {
  for (size_t k = 0; k < f->points.size(); ++k) {
    const auto& p = f->points[k];
    const double elevation = std::atan2(p.z, std::hypot(p.x, p.y));
    if (std::abs(std::atan2(p.y, p.x)) > 0.6 || elevation < -12.0 * M_PI / 180.0) f->patch[k] = -1;
  }
}

TEST(MrfTemporalLinks, CoreMeshHitsEqualWholeMeshHits) {
  Frame a = Scan(Street(), 0, 0, 0);
  KeepPatchesAhead(&a);
  ScanMeshOptions whole_options;
  whole_options.core_margin_rad = -1.0f;
  auto core = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  auto whole = ScanScene::Build(AsLink(a, a.T_world_cam0), whole_options).value();
  ASSERT_EQ(core->num_triangles(), whole->num_triangles());
  EXPECT_LT(core->num_core_triangles(), core->num_triangles() * 8 / 10);
  EXPECT_EQ(whole->num_core_triangles(), whole->num_triangles());
  EXPECT_FALSE(core->full_mesh_built());

  std::mt19937 rng(3);
  std::uniform_real_distribution<float> azimuth(-1.9f, 1.9f), elevation(-0.45f, 0.05f);
  auto direction = [&] {
    const float az = azimuth(rng), el = elevation(rng);
    return Eigen::Vector3f(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                           std::sin(el));
  };
  auto expect_same = [](const ScanScene::Hit& want, const ScanScene::Hit& got) {
    EXPECT_EQ(want.hit, got.hit);
    EXPECT_EQ(want.distance_m, got.distance_m);
    EXPECT_EQ(want.patch, got.patch);
  };
  // Rays in the core first: the whole mesh is not needed for them.
  int inside = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3f d = direction();
    if (!core->InCore(d)) continue;
    ++inside;
    expect_same(whole->Cast(d, 80.0f).value(), core->Cast(d, 80.0f).value());
  }
  EXPECT_GT(inside, 200);
  EXPECT_FALSE(core->full_mesh_built());
  int outside = 0, hits = 0;
  for (int packet = 0; packet < 200; ++packet) {
    Eigen::Vector3f dirs[16];
    float reach[16];
    ScanScene::Hit want[16], got[16];
    const int n = 1 + packet % 16;
    for (int l = 0; l < n; ++l) dirs[l] = direction(), reach[l] = 5.0f + float(l) * 4.0f;
    EXPECT_EQ(whole->CastPacket(dirs, reach, n, want).value(), 0);
    outside += core->CastPacket(dirs, reach, n, got).value();
    for (int l = 0; l < n; ++l) {
      expect_same(want[l], got[l]);
      expect_same(whole->Cast(dirs[l], reach[l]).value(), core->Cast(dirs[l], reach[l]).value());
      hits += got[l].hit;
    }
  }
  EXPECT_GT(outside, 200);
  EXPECT_GT(hits, 300);
  EXPECT_TRUE(core->full_mesh_built());
}

// Refuses every Embree allocation while alive (the out-of-memory path), on again at scope exit
// even when an assertion returns early.
struct EmbreeOutOfMemory {
  EmbreeOutOfMemory() { internal::SetEmbreeAllocationsFailForTesting(true); }
  ~EmbreeOutOfMemory() { internal::SetEmbreeAllocationsFailForTesting(false); }
};

// An Embree failure while building the whole-scan mesh on first need (a ray outside the core)
// used to abort the process (UL_CHECK); it must fail the linking with a Status instead, the
// same one for every caller and thread, while casts inside the core keep working.
TEST(MrfTemporalLinks, WholeMeshBuildFailureIsAStatus) {
  Frame a = Scan(Street(), 0, 0, 0);
  KeepPatchesAhead(&a);
  const Frame b = Scan(Street(), 1.0, 0.2, 0.05);  // patches all round: rays outside a's core
  auto scene = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  const auto healthy = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  ASSERT_LT(scene->num_core_triangles(), scene->num_triangles());
  const Eigen::Vector3f behind(-1, 0, -0.1f);
  ASSERT_FALSE(scene->InCore(behind.normalized()));
  std::string message;
  {
    EmbreeOutOfMemory oom;
    const auto links = LinkPatches(*scene, AsLink(b, b.T_world_cam0));
    ASSERT_FALSE(links.ok());
    EXPECT_EQ(links.status().code(), ErrorCode::kInternal);
    message = links.status().message();
    EXPECT_NE(message.find("whole-scan mesh"), std::string::npos) << message;
    EXPECT_NE(message.find("Embree error"), std::string::npos) << message;
    EXPECT_FALSE(scene->full_mesh_built());
    // A build that fails at once (the core) is a Status too.
    const auto fresh = ScanScene::Build(AsLink(a, a.T_world_cam0));
    ASSERT_FALSE(fresh.ok());
    EXPECT_EQ(fresh.status().code(), ErrorCode::kInternal);
    EXPECT_NE(fresh.status().message().find("core mesh"), std::string::npos)
        << fresh.status().message();
  }
  // The failure is kept: later casts that need the whole mesh, from any thread, get the same
  // Status; casts in the core still hit.
  std::vector<std::string> seen(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < seen.size(); ++t) {
    threads.emplace_back([&, t] {
      const auto r = scene->Cast(behind.normalized(), 80.0f);
      seen[t] = r.ok() ? "ok" : r.status().message();
    });
  }
  for (auto& t : threads) t.join();
  for (const auto& m : seen) EXPECT_EQ(m, message);
  EXPECT_EQ(LinkPatches(*scene, AsLink(b, b.T_world_cam0)).status().message(), message);
  int cast = 0, hit = 0;
  for (size_t k = 0; k < a.points.size() && cast < 100; k += 7) {
    const Eigen::Vector3f p(a.points[k].x, a.points[k].y, a.points[k].z);
    if (a.patch[k] < 0 || !scene->InCore(p.normalized())) continue;
    ++cast;
    const auto inside = scene->Cast(p.normalized(), p.norm() + 1.0f);
    ASSERT_TRUE(inside.ok()) << inside.status().ToString();
    const auto want = healthy->Cast(p.normalized(), p.norm() + 1.0f).value();
    EXPECT_EQ(inside->hit, want.hit);
    EXPECT_EQ(inside->patch, want.patch);
    hit += inside->hit;
  }
  EXPECT_EQ(cast, 100);
  EXPECT_GT(hit, 50);
  // With memory back, a new scene of the same frame links.
  auto rebuilt = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  const auto links = LinkPatches(*rebuilt, AsLink(b, b.T_world_cam0));
  ASSERT_TRUE(links.ok()) << links.status().ToString();
  EXPECT_FALSE(links->empty());
  EXPECT_TRUE(rebuilt->full_mesh_built());
}

// MeshScan (what ScanScene::Build meshes) against the plain MeshScanRef: the same triangles in
// the same order, the same core triangles and region, to the bit.
void ExpectSameMesh(const LinkFrame& frame, const ScanMeshOptions& options) {
  internal::ScanMesh got;
  got.vertex_points = {9};  // stale contents must be overwritten
  got.triangles = {1, 2, 3};
  got.core_triangles = {4, 5, 6};
  internal::MeshScan(frame, options, &got);
  const internal::ScanMesh want = internal::MeshScanRef(frame, options);
  EXPECT_EQ(got.num_rings, want.num_rings);
  EXPECT_EQ(got.has_core, want.has_core);
  EXPECT_EQ(got.centre, want.centre);
  EXPECT_EQ(got.core_half, want.core_half);
  EXPECT_EQ(got.slope_lo, want.slope_lo);
  EXPECT_EQ(got.slope_hi, want.slope_hi);
  EXPECT_TRUE(want.vertex_points.empty());
  EXPECT_TRUE(std::is_sorted(got.vertex_points.begin(), got.vertex_points.end()));
  EXPECT_LE(got.vertex_points.size(), frame.points.size());
  // MeshScan's triangles index its vertices; as points they are the reference's.
  const auto as_points = [&](std::vector<uint32_t> triangles) {
    for (uint32_t& v : triangles) v = v < got.vertex_points.size() ? got.vertex_points[v] : ~0u;
    return triangles;
  };
  ASSERT_EQ(got.triangles.size(), want.triangles.size());
  EXPECT_TRUE(as_points(got.triangles) == want.triangles);
  EXPECT_EQ(got.core_triangles.size(), want.core_triangles.size());
  EXPECT_TRUE(as_points(got.core_triangles) == want.core_triangles);
}

TEST(MrfTemporalLinks, ScanMeshMatchesReference) {
  std::mt19937 rng(17);
  ScanMeshOptions whole_scan, no_core, tight;
  whole_scan.sector_margin_rad = -1.0f;
  no_core.core_margin_rad = -1.0f;
  tight.max_edge_m = 0.2f;
  tight.min_range_m = 4.0f;
  tight.core_margin_rad = 0.0f;
  tight.core_slope_margin = 0.0f;
  int meshes = 0;
  for (int trial = 0; trial < 12; ++trial) {
    Frame f = Scan(Street(), 0.7 * trial, 0.1 * (trial % 3), 0.4 * trial);
    if (trial % 3 == 1) KeepPatchesAhead(&f);
    if (trial % 3 == 2) {  // jittered points, some dropped, random patches
      std::normal_distribution<float> jitter(0.0f, 0.05f);
      Frame g = f;
      g.points.clear();
      g.patch.clear();
      for (size_t k = 0; k < f.points.size(); ++k) {
        if (rng() % 10 == 0) continue;
        io::LidarPoint p = f.points[k];
        p.x += jitter(rng), p.y += jitter(rng), p.z += jitter(rng);
        g.points.push_back(p);
        g.patch.push_back(rng() % 4 == 0 ? -1 : int32_t(rng() % 50));
      }
      f = std::move(g);
    }
    if (trial == 9) std::fill(f.patch.begin(), f.patch.end(), -1);  // no patch points
    for (const ScanMeshOptions& options : {ScanMeshOptions{}, whole_scan, no_core, tight}) {
      SCOPED_TRACE(::testing::Message() << "trial " << trial);
      ExpectSameMesh(AsLink(f, f.T_world_cam0), options);
      ++meshes;
    }
  }
  EXPECT_EQ(meshes, 48);
  // Degenerate scans: empty, one point, one ring.
  const std::vector<io::LidarPoint> few = {{5, 0, 0, 0}, {5, 0.1f, 0, 0}, {5, 0.2f, 0.1f, 0}};
  const std::vector<int32_t> few_patch = {0, -1, 0};
  for (size_t n = 0; n <= few.size(); ++n) {
    ExpectSameMesh({std::span(few).first(n), std::span(few_patch).first(n)}, {});
  }
}

// The same on real scans: every frame of the KITTI mini set, patches from the camera's view.
TEST(MrfTemporalLinks, ScanMeshOfKittiFramesMatchesReference) {
  UL_REQUIRE_KITTI_MINI(root);
  int frames = 0;
  for (const char* seq : {"00", "02"}) {
    const auto dir = root / "sequences" / seq;
    const auto calib = io::LoadCalibration(dir / "calib.txt");
    const auto poses = io::LoadPoses(dir / "poses.txt");
    ASSERT_TRUE(calib.ok() && poses.ok());
    for (size_t i = 0; i < 10; ++i) {
      char name[16];
      std::snprintf(name, sizeof(name), "%06zu", i);
      const auto scene = io::LoadScene(dir, name, i, *calib, (*poses)[i]);
      ASSERT_TRUE(scene.ok()) << scene.status().ToString();
      const auto view =
          io::ProjectToCamera(*calib, scene->points, scene->image.cols, scene->image.rows);
      std::vector<uint8_t> in(scene->points.size(), 0);
      for (uint32_t k : view.point) in[k] = 1;
      const auto patches = MakeVoxelPatches(scene->points, in);
      SCOPED_TRACE(::testing::Message() << seq << "/" << name);
      ExpectSameMesh({scene->points, patches.patch_of_point}, {});
      ++frames;
    }
  }
  EXPECT_EQ(frames, 20);
}

TEST(MrfTemporalLinks, SceneCacheBuildsOncePerFrame) {
  const Frame a = Scan(Street(), 0, 0, 0);
  ScanSceneCache cache(2);
  auto s1 = cache.Get(7, AsLink(a, a.T_world_cam0)).value();
  auto s2 = cache.Get(7, AsLink(a, a.T_world_cam0)).value();
  EXPECT_EQ(s1.get(), s2.get());
  EXPECT_EQ(cache.builds(), 1u);
  (void)cache.Get(8, AsLink(a, a.T_world_cam0)).value();
  (void)cache.Get(9, AsLink(a, a.T_world_cam0)).value();  // evicts 7
  (void)cache.Get(7, AsLink(a, a.T_world_cam0)).value();
  EXPECT_EQ(cache.builds(), 4u);
}

TEST(MrfTemporalLinks, RejectsBadInput) {
  const Frame a = Scan(Street(), 0, 0, 0);
  std::vector<int32_t> short_ids(a.points.size() - 1, 0);
  LinkFrame bad{a.points, short_ids, a.T_world_cam0, TCam0Lidar()};
  const auto r = ScanScene::Build(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("patch ids"), std::string::npos);
  auto scene = ScanScene::Build(AsLink(a, a.T_world_cam0)).value();
  Eigen::Matrix4d nan_pose = a.T_world_cam0;
  nan_pose(0, 3) = std::nan("");
  EXPECT_EQ(LinkPatches(*scene, AsLink(a, nan_pose)).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(LinkPatches(*scene, bad).status().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace ul::mrf

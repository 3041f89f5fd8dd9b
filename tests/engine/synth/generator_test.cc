// Tests engine/synth (issue 3) through the files it writes and the readers of engine/io/kitti.h:
// byte-identical output across thread counts and runs; lidar labels equal the class of the
// primitive each ray hit (re-cast with single rays, independent of the packet path); projected
// points land on pixels of their own class (>= 97% where the 3x3 pixel neighbourhood is one class:
// the lidar and camera centres differ by ~0.3 m, so occlusion edges are excepted); all seven
// classes in the default drive; poses.txt equals the drive; odometry noise drifts only poses.txt.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "engine/io/atomic_file.h"
#include "engine/io/kitti.h"
#include "engine/synth/generator.h"
#include "tests/testing/shared_data.h"

namespace ul::synth {
namespace {
namespace fs = std::filesystem;

SynthOptions SmallOptions() {
  SynthOptions o;
  o.sequences = 2;
  o.frames = 3;
  o.seed = 7;
  o.width = 320;
  o.height = 96;
  o.beams = 16;
  o.azimuth_step_deg = 0.5;
  return o;
}

std::vector<fs::path> FilesUnder(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), root));
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(SynthGeneratorTest, ByteIdenticalAcrossThreadCountsAndRuns) {
  const fs::path a = testing::MakeTempDir("synth_a"), b = testing::MakeTempDir("synth_b");
  SynthOptions o = SmallOptions();
  o.threads = 1;
  ASSERT_TRUE(WriteSynthDataset(a, o).ok());
  o.threads = 2;
  ASSERT_TRUE(WriteSynthDataset(b, o).ok());
  const auto files = FilesUnder(a);
  ASSERT_EQ(files, FilesUnder(b));
  // 2 sequences x (calib, poses, times + 3 frames x 4 files).
  ASSERT_EQ(files.size(), 2u * (3 + 3 * 4));
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    EXPECT_EQ(io::ReadFile(a / f).value(), io::ReadFile(b / f).value());
  }
  // A different seed gives a different city.
  const fs::path c = testing::MakeTempDir("synth_c");
  o.seed = 8;
  o.sequences = 1;
  ASSERT_TRUE(WriteSynthDataset(c, o).ok());
  EXPECT_NE(io::ReadFile(a / "sequences/00/image_2/000000.png").value(),
            io::ReadFile(c / "sequences/00/image_2/000000.png").value());
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(c);
}

TEST(SynthGeneratorTest, LidarLabelIsClassOfTheHitPrimitive) {
  SynthOptions o = SmallOptions();
  o.beams = 32;
  o.azimuth_step_deg = 0.4;
  auto device = RayDevice::Create();
  ASSERT_TRUE(device.ok());
  auto seq = SynthSequence::Create(o, 0, *device);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  const int frame = 2;
  auto data = (*seq)->Render(frame);
  ASSERT_TRUE(data.ok());
  TriangleMesh traffic_mesh;
  RayScene traffic;
  auto view = (*seq)->ViewAt(frame, &traffic_mesh, &traffic);
  ASSERT_TRUE(view.ok());
  const LidarScan& scan = data->scan;
  ASSERT_GT(scan.points.size(), 1000u);
  const Eigen::Matrix4d T = WorldFromBody((*seq)->drive()[frame]) * (*seq)->rig().T_body_lidar;
  const Eigen::Matrix3f R = T.block<3, 3>(0, 0).cast<float>();
  const Eigen::Vector3f origin = T.block<3, 1>(0, 3).cast<float>();
  size_t same_primitive = 0;
  for (size_t i = 0; i < scan.points.size(); ++i) {
    const RayHit& hit = scan.hits[i];
    const TriangleMesh& mesh = hit.dynamic ? traffic_mesh : (*seq)->world().mesh;
    ASSERT_LT(hit.primitive, mesh.num_triangles());
    const uint8_t cls = (*seq)->world().materials[mesh.material[hit.primitive]].label;
    ASSERT_EQ(scan.labels[i], cls) << "point " << i;
    // Single-ray re-cast of the same beam and column.
    const Eigen::Vector3f dir = R * LidarRayDirection((*seq)->lidar(), scan.ring[i], scan.column[i]);
    const RayHit again = view->Cast(origin, dir, 200.0f);
    ASSERT_TRUE(again.hit);
    EXPECT_EQ(view->ClassOf(again), cls) << "point " << i;
    same_primitive += again.primitive == hit.primitive && again.dynamic == hit.dynamic;
    // The point lies on its ray at the hit distance, up to the range noise (<= 3.5 sigma).
    const io::LidarPoint& p = scan.points[i];
    const float range = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    EXPECT_NEAR(range, again.t, 3.5 * (*seq)->lidar().range_noise_m + 1e-3);
    EXPECT_GE(p.reflectance, 0.0f);
    EXPECT_LE(p.reflectance, 1.0f);
  }
  EXPECT_GE(same_primitive, scan.points.size() * 999 / 1000);
  // Ring by ring, azimuth increasing within a ring.
  for (size_t i = 1; i < scan.points.size(); ++i) {
    ASSERT_TRUE(scan.ring[i] > scan.ring[i - 1] || (scan.ring[i] == scan.ring[i - 1] && scan.column[i] > scan.column[i - 1]));
  }
}

// Loads every frame of `root` through engine/io and checks point/pixel agreement.
void ExpectProjectionAgrees(const fs::path& root, int sequences, int frames, double min_share) {
  for (int s = 0; s < sequences; ++s) {
    const fs::path seq = root / "sequences" / (s < 10 ? "0" + std::to_string(s) : std::to_string(s));
    auto calib = io::LoadCalibration(seq / "calib.txt");
    ASSERT_TRUE(calib.ok()) << calib.status().ToString();
    auto poses = io::LoadPoses(seq / "poses.txt");
    ASSERT_TRUE(poses.ok()) << poses.status().ToString();
    ASSERT_EQ(poses->size(), static_cast<size_t>(frames));
    EXPECT_TRUE(poses->front().isApprox(Eigen::Matrix4d::Identity(), 1e-9));
    for (int f = 0; f < frames; ++f) {
      char name[16];
      std::snprintf(name, sizeof(name), "%06d", f);
      auto scene = io::LoadScene(seq, name, f, *calib, (*poses)[f]);
      ASSERT_TRUE(scene.ok()) << scene.status().ToString();
      ASSERT_EQ(scene->labels.size(), scene->points.size());
      const cv::Mat labels = cv::imread((seq / "image_2_labels" / (std::string(name) + ".png")).string(),
                                        cv::IMREAD_UNCHANGED);
      ASSERT_EQ(labels.type(), CV_8UC1);
      ASSERT_EQ(labels.size(), scene->image.size());
      const auto view = io::ProjectToCamera(*calib, scene->points, labels.cols, labels.rows);
      ASSERT_GT(view.size(), 50u);
      size_t checked = 0, agree = 0;
      for (size_t k = 0; k < view.size(); ++k) {
        const int u = static_cast<int>(view.pixel[k].x()), v = static_cast<int>(view.pixel[k].y());
        if (u < 1 || v < 1 || u + 1 >= labels.cols || v + 1 >= labels.rows) continue;
        const uint8_t c = labels.at<uint8_t>(v, u);
        bool uniform = true;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) uniform = uniform && labels.at<uint8_t>(v + dv, u + du) == c;
        if (!uniform) continue;
        ++checked;
        agree += scene->labels[view.point[k]] == c;
      }
      ASSERT_GT(checked, view.size() / 3);
      EXPECT_GE(static_cast<double>(agree), min_share * checked) << seq << " frame " << f << ": " << agree << "/"
                                                                 << checked;
    }
  }
}

TEST(SynthGeneratorTest, ProjectedPointsLandOnPixelsOfTheirClass) {
  const fs::path root = testing::MakeTempDir("synth_proj");
  SynthOptions o = SmallOptions();
  ASSERT_TRUE(WriteSynthDataset(root, o).ok());
  ExpectProjectionAgrees(root, o.sequences, o.frames, 0.97);
  fs::remove_all(root);
}

TEST(SynthGeneratorTest, DefaultSizeFrameLoadsAndProjects) {
  const fs::path root = testing::MakeTempDir("synth_full");
  SynthOptions o;  // 1241x376, 64 beams
  o.frames = 1;
  ASSERT_TRUE(WriteSynthDataset(root, o).ok());
  ExpectProjectionAgrees(root, 1, 1, 0.97);
  auto calib = io::LoadCalibration(root / "sequences/00/calib.txt");
  ASSERT_TRUE(calib.ok());
  EXPECT_NEAR(calib->P2(0, 0), 718.856, 1e-6);
  EXPECT_NEAR(calib->P2(0, 2), 607.1928, 1e-6);
  EXPECT_NEAR(calib->P2(1, 2), 185.2157, 1e-6);
  // Tr maps the lidar's x (forward) to camera z, y (left) to -x, z (up) to -y.
  const Eigen::Matrix3d R = calib->T_cam0_lidar.block<3, 3>(0, 0);
  EXPECT_NEAR(R(2, 0), 1.0, 1e-12);
  EXPECT_NEAR(R(0, 1), -1.0, 1e-12);
  EXPECT_NEAR(R(1, 2), -1.0, 1e-12);
  const auto size = fs::file_size(root / "sequences/00/velodyne/000000.bin") / 16;
  EXPECT_GT(size, 80000u);   // KITTI scans hold ~120k points
  EXPECT_LT(size, 160000u);
  const cv::Mat image = cv::imread((root / "sequences/00/image_2/000000.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(image.cols, 1241);
  EXPECT_EQ(image.rows, 376);
  EXPECT_EQ(image.type(), CV_8UC3);
  fs::remove_all(root);
}

TEST(SynthGeneratorTest, DefaultDriveContainsAllSevenClasses) {
  // The default city and drive (seed 1, 100 frames), at reduced resolution.
  const fs::path root = testing::MakeTempDir("synth_classes");
  SynthOptions o;
  o.width = 310;
  o.height = 94;
  o.beams = 32;
  o.azimuth_step_deg = 0.34;
  auto summary = WriteSynthDataset(root, o);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  uint64_t pixels = 0, points = 0;
  for (int k = 0; k < kNumPaper7Ids; ++k) {
    pixels += summary->pixels_per_class[k];
    points += summary->points_per_class[k];
  }
  for (int k = 1; k < kNumPaper7Ids; ++k) {
    SCOPED_TRACE(k);
    EXPECT_GT(summary->pixels_per_class[k], pixels / 1000) << "class " << k << " under 0.1% of the pixels";
    EXPECT_GT(summary->points_per_class[k], 0u);
  }
  EXPECT_EQ(summary->points_per_class[0], 0u);  // every return hit something
  // Plausible proportions: ground (tarmac) and walls dominate, like a street.
  EXPECT_GT(summary->pixels_per_class[kTarmac], pixels / 8);
  EXPECT_GT(summary->pixels_per_class[kTexturedWall] + summary->pixels_per_class[kSmoothWall], pixels / 10);
  EXPECT_GT(summary->points_per_class[kTarmac], points / 5);
  fs::remove_all(root);
}

TEST(SynthGeneratorTest, PosesEqualTheDriveAndOdometryNoiseOnlyDriftsPoses) {
  const fs::path root = testing::MakeTempDir("synth_poses");
  SynthOptions o = SmallOptions();
  o.sequences = 1;
  o.frames = 3;
  o.odometry_noise = 0.05;
  ASSERT_TRUE(WriteSynthDataset(root, o).ok());
  auto device = RayDevice::Create();
  auto seq = SynthSequence::Create(o, 0, *device);
  ASSERT_TRUE(seq.ok());
  auto truth = io::LoadPoses(root / "sequences/00/poses_true.txt");
  auto noisy = io::LoadPoses(root / "sequences/00/poses.txt");
  ASSERT_TRUE(truth.ok() && noisy.ok());
  ASSERT_EQ(truth->size(), 3u);
  ASSERT_EQ(noisy->size(), 3u);
  const Rig& rig = (*seq)->rig();
  for (size_t k = 0; k + 1 < truth->size(); ++k) {
    const Eigen::Matrix4d Ti = WorldFromBody((*seq)->drive()[k]) * rig.T_body_cam0;
    const Eigen::Matrix4d Tj = WorldFromBody((*seq)->drive()[k + 1]) * rig.T_body_cam0;
    const Eigen::Matrix4d want = Tj.inverse() * Ti;
    const Eigen::Matrix4d got = io::RelativeTransform((*truth)[k], (*truth)[k + 1]);
    EXPECT_TRUE(got.isApprox(want, 1e-6)) << got << "\nvs\n" << want;
    const double step = want.block<3, 1>(0, 3).norm();
    EXPECT_GE(step, 0.8 - 1e-6);  // 8..12 m/s, 0.1 s apart
    EXPECT_LE(step, 1.2 + 1e-6);
  }
  EXPECT_TRUE((*noisy)[0].isApprox((*truth)[0]));
  EXPECT_FALSE((*noisy)[2].isApprox((*truth)[2], 1e-6));
  // The sensor data are the noise-free ones.
  const fs::path clean = testing::MakeTempDir("synth_poses_clean");
  o.odometry_noise = 0.0;
  ASSERT_TRUE(WriteSynthDataset(clean, o).ok());
  EXPECT_FALSE(fs::exists(clean / "sequences/00/poses_true.txt"));
  EXPECT_EQ(io::ReadFile(clean / "sequences/00/poses.txt").value(),
            io::ReadFile(root / "sequences/00/poses_true.txt").value());
  EXPECT_EQ(io::ReadFile(clean / "sequences/00/velodyne/000002.bin").value(),
            io::ReadFile(root / "sequences/00/velodyne/000002.bin").value());
  fs::remove_all(root);
  fs::remove_all(clean);
}

TEST(SynthDriveTest, FollowsTheStreetsWithTurnsAtKittiSpeed) {
  const World world = GenerateWorld(3);
  const StreetGrid& g = world.streets;
  for (uint64_t seed : {1u, 2u, 3u}) {
    const auto drive = PlanDrive(g, 900, 0.1, seed);
    ASSERT_EQ(drive.size(), 900u);
    double turned = 0.0;
    for (size_t k = 0; k < drive.size(); ++k) {
      const auto& p = drive[k];
      // On the road: within the road half width of some centreline.
      double best = 1e9;
      for (float x : g.x_m) best = std::min(best, std::abs(p.xy.x() - x));
      for (float y : g.y_m) best = std::min(best, std::abs(p.xy.y() - y));
      EXPECT_LT(best, g.road_half_width_m - 1.0) << "frame " << k;
      EXPECT_GE(p.speed_mps, 8.0);
      EXPECT_LE(p.speed_mps, 12.0);
      if (k > 0) {
        const double step = (p.xy - drive[k - 1].xy).norm();
        // Arc length along the path; on a turn the chord is shorter by s^3 / (24 r^2) < 2.5 mm.
        EXPECT_NEAR(step, drive[k - 1].speed_mps * 0.1, 2.5e-3);
        turned += std::abs(std::remainder(p.yaw_rad - drive[k - 1].yaw_rad, 2 * M_PI));
      }
    }
    EXPECT_GT(turned, 1.4) << "seed " << seed << ": no turn in 90 s";
  }
}

TEST(SynthWorldTest, EveryTriangleHasAClassAndCitiesDiffer) {
  const World a = GenerateWorld(1), b = GenerateWorld(2);
  ASSERT_GT(a.mesh.num_triangles(), 10000u);
  std::set<int> classes;
  for (uint16_t m : a.mesh.material) {
    ASSERT_LT(m, a.materials.size());
    const int label = a.materials[m].label;
    ASSERT_GE(label, 1);
    ASSERT_LE(label, 7);
    classes.insert(label);
  }
  EXPECT_EQ(classes.size(), 7u);
  EXPECT_NE(a.mesh.xyz, b.mesh.xyz);
  EXPECT_EQ(a.mesh.xyz, GenerateWorld(1).mesh.xyz);
}

TEST(SynthOptionsTest, RejectsBadOptionsNamingThem) {
  const std::vector<std::pair<std::function<void(SynthOptions&)>, std::string>> cases = {
      {[](SynthOptions& o) { o.frames = 0; }, "--frames"},
      {[](SynthOptions& o) { o.sequences = 0; }, "--sequences"},
      {[](SynthOptions& o) { o.width = 100000; }, "--width"},
      {[](SynthOptions& o) { o.height = 2; }, "--height"},
      {[](SynthOptions& o) { o.beams = 0; }, "--beams"},
      {[](SynthOptions& o) { o.threads = -1; }, "--threads"},
      {[](SynthOptions& o) { o.odometry_noise = std::nan(""); }, "--odometry-noise"},
      {[](SynthOptions& o) { o.azimuth_step_deg = 0.0; }, "--azimuth-step"},
  };
  for (const auto& [mutate, name] : cases) {
    SynthOptions o;
    mutate(o);
    const Status s = ValidateSynthOptions(o);
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument) << name;
    EXPECT_NE(s.message().find(name), std::string::npos) << s.message();
  }
  EXPECT_TRUE(ValidateSynthOptions(SynthOptions{}).ok());
}

// The column count is rounded after clamping, so a step the options check would refuse (0, NaN,
// negative, tiny) still gives a count the scan can index (16-bit columns), and a valid step
// gives round(360 / step).
TEST(SynthLidarTest, AzimuthColumnsStayInRangeForAnyStep) {
  LidarConfig c;
  const auto columns = [&](double step) {
    c.azimuth_step_deg = step;
    return AzimuthColumns(c);
  };
  EXPECT_EQ(columns(0.17), 2118);  // 2117.6
  EXPECT_EQ(columns(0.01), 36000);
  EXPECT_EQ(columns(10.0), 36);
  EXPECT_EQ(columns(400.0), 1);
  EXPECT_EQ(columns(0.0), kMaxAzimuthColumns);
  EXPECT_EQ(columns(1e-300), kMaxAzimuthColumns);
  EXPECT_EQ(columns(std::numeric_limits<double>::infinity()), 1);
  EXPECT_EQ(columns(-1.0), 1);
  EXPECT_EQ(columns(std::nan("")), 1);
}

TEST(SynthOptionsTest, UnwritableOutputFolderIsAnIoError) {
  const fs::path dir = testing::MakeTempDir("synth_unwritable");
  std::ofstream(dir / "file") << "x";
  SynthOptions o = SmallOptions();
  const auto r = WriteSynthDataset(dir / "file" / "out", o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kIoError);
  EXPECT_NE(r.status().message().find((dir / "file" / "out").string()), std::string::npos) << r.status().message();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::synth

// Runs the whole front end on real KITTI frames and checks its invariants (every in-view point in
// exactly one patch or counted as dropped, a few hundred patches, finite normalised features),
// the bad-input cases of the issue (tiny image, empty view, points behind the camera, a view
// projected for another image size), and the CLI commands' exit codes and outputs.
#include "engine/frontend/frontend.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::frontend {
namespace {

io::Scene LoadFrame(const std::filesystem::path& root, const std::string& seq, const std::string& frame) {
  const auto dir = root / "sequences" / seq;
  auto calib = io::LoadCalibration(dir / "calib.txt");
  EXPECT_TRUE(calib.ok());
  auto scene = io::LoadScene(dir, frame, std::stoul(frame), *calib, Eigen::Matrix4d::Identity());
  EXPECT_TRUE(scene.ok()) << scene.status().ToString();
  return std::move(scene).value();
}

TEST(FrontendTest, KittiFrameInvariants) {
  UL_REQUIRE_KITTI_MINI(root);
  const io::Scene scene = LoadFrame(root, "00", "000000");
  io::CameraView view;
  auto res = RunFrontend(scene, FrontendConfig(), &view);
  ASSERT_TRUE(res.ok()) << res.status().ToString();
  const size_t n = view.size();
  ASSERT_GT(n, 10000u);
  // Vertical axis: the lidar z axis in camera 0 is close to -y.
  EXPECT_GT(res->up_cam0.dot(Eigen::Vector3f(0, -1, 0)), 0.99f);
  const auto& patches = res->patches;
  EXPECT_GT(patches.patches.size(), 150u);
  EXPECT_LT(patches.patches.size(), 1500u);
  std::vector<int> seen(n, 0);
  for (size_t p = 0; p < patches.patches.size(); ++p) {
    for (const uint32_t i : patches.patches[p].points) {
      ASSERT_LT(i, n);
      ++seen[i];
      EXPECT_EQ(patches.patch_of_point[i], static_cast<int>(p));
    }
  }
  size_t kept = 0;
  for (size_t i = 0; i < n; ++i) {
    ASSERT_LE(seen[i], 1);
    kept += seen[i];
  }
  EXPECT_EQ(kept + patches.dropped_small_patch, n);
  EXPECT_EQ(res->feature_point.size(), kept);
  ASSERT_EQ(res->features.size(), kept * kFeatureDim);
  for (const float f : res->features) ASSERT_TRUE(std::isfinite(f));
  // Ground points face up: cos(normal, vertical) near 1 for most points below the horizon.
  size_t ground = 0, upright = 0;
  for (size_t r = 0; r < kept; ++r) {
    const uint32_t i = res->feature_point[r];
    if (view.xyz_cam0[i].y() > 1.4f) {  // camera is ~1.65 m above the road
      ++ground;
      upright += res->features[r * kFeatureDim + feature_index::kCosVertical] > 0.95f;
    }
  }
  EXPECT_GT(upright, ground * 7 / 10);
  EXPECT_FALSE(patches.edges.empty());
}

TEST(FrontendTest, BadInputGivesErrorsOrEmptyResults) {
  const cv::Mat img(40, 60, CV_8UC3, cv::Scalar(10, 20, 30));
  const Eigen::Vector3f up(0, -1, 0);
  // Empty view (no point in view, e.g. all behind the camera): superpixels, nothing else.
  auto empty = RunFrontend(img, io::CameraView(), up, FrontendConfig());
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_EQ(empty->superpixels.count, 1);
  EXPECT_TRUE(empty->patches.patches.empty());
  EXPECT_TRUE(empty->features.empty());
  // All points behind the camera, through the Scene entry point.
  io::Scene scene;
  scene.image = img;
  scene.calib.T_cam0_lidar.setIdentity();
  scene.calib.P2 << 50, 0, 30, 0, 0, 50, 20, 0, 0, 0, 1, 0;
  for (int i = 0; i < 100; ++i) scene.points.push_back({0.01f * i, 0.0f, -5.0f, 0.0f});
  auto behind = RunFrontend(scene, FrontendConfig());
  ASSERT_TRUE(behind.ok()) << behind.status().ToString();
  EXPECT_TRUE(behind->patches.patches.empty());
  // The same points in front are used.
  for (auto& p : scene.points) p.z = 5.0f;
  auto front = RunFrontend(scene, FrontendConfig());
  ASSERT_TRUE(front.ok()) << front.status().ToString();
  EXPECT_EQ(front->planes.segment.size(), 100u);
  // A view projected for a larger image.
  io::CameraView big = io::ProjectToCamera(scene.calib, scene.points, 600, 400);
  big.pixel.push_back({500.0f, 300.0f});
  big.point.push_back(0);
  big.depth_m.push_back(5.0f);
  big.xyz_cam0.emplace_back(0, 0, 5);
  auto mismatch = RunFrontend(img, big, up, FrontendConfig());
  EXPECT_EQ(mismatch.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(mismatch.status().message().find("another image size"), std::string::npos);
  // Smaller than the 15x15 window.
  auto tiny = RunFrontend(cv::Mat(10, 10, CV_8UC3, cv::Scalar(0)), io::CameraView(), up, FrontendConfig());
  EXPECT_EQ(tiny.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(tiny.status().message().find("15x15"), std::string::npos);
}

int RunCli(const std::string& args) {
  const std::string cmd = std::string(UL_CLI_PATH) + " " + args + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(FrontendCliTest, InspectWritesPngsAndBenchWritesJson) {
  UL_REQUIRE_KITTI_MINI(root);
  const auto dir = ::ul::testing::MakeTempDir("frontend_cli");
  ASSERT_EQ(RunCli("inspect --data " + root.string() + " --sequence 00 --frame 000001 --out " +
                   (dir / "png").string()),
            0);
  for (const char* f : {"superpixels.png", "planes.png", "patch_graph.png"}) {
    EXPECT_GT(std::filesystem::file_size(dir / "png" / f), 10000u) << f;
  }
  ASSERT_EQ(RunCli("bench frontend --data " + root.string() + " --repeats 1 --max-frames 1 --json " +
                   (dir / "b.json").string()),
            0);
  std::ifstream in(dir / "b.json");
  const auto j = nlohmann::json::parse(in);
  for (const char* k : {"superpixels_ms", "opencv_superpixels_ms", "planes_ms", "patches_ms", "features_ms"}) {
    EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_GT(j[k].get<double>(), 0.0) << k;
  }
  // Settings from a training config: coarser superpixels, fewer patches, all in the JSON.
  ::ul::testing::WriteText(dir / "fe.json", R"({"superpixels": {"k": 1600}, "patches": {"min_points": 20}})");
  ASSERT_EQ(RunCli("bench frontend --data " + root.string() + " --repeats 1 --max-frames 1 --config " +
                   (dir / "fe.json").string() + " --json " + (dir / "c.json").string()),
            0);
  std::ifstream in2(dir / "c.json");
  const auto c = nlohmann::json::parse(in2);
  EXPECT_EQ(c["settings"]["k"].get<double>(), 1600.0);
  EXPECT_EQ(c["settings"]["min_patch_points"].get<int>(), 20);
  EXPECT_LT(c["superpixels"].get<double>(), j["superpixels"].get<double>());
  EXPECT_LT(c["patches"].get<double>(), j["patches"].get<double>());
  EXPECT_EQ(RunCli("inspect --data " + root.string() + " --sequence 00 --frame 000001 --out " +
                   (dir / "png2").string() + " --config " + (dir / "fe.json").string()),
            0);
  ::ul::testing::WriteText(dir / "typo.json", R"({"patches": {"min_pts": 20}})");
  EXPECT_EQ(RunCli("inspect --data " + root.string() + " --sequence 00 --frame 000001 --out " +
                   (dir / "png3").string() + " --config " + (dir / "typo.json").string()),
            1);
  EXPECT_EQ(RunCli("inspect --data " + root.string() + " --sequence 00 --frame 000001 --out " +
                   (dir / "png3").string() + " --config a.json --model b.ulm"),
            1);
  // Missing frame / data: runtime errors (exit 1); bad usage: exit 2.
  EXPECT_EQ(RunCli("inspect --data " + root.string() + " --sequence 00 --frame 999999 --out " + dir.string()), 1);
  EXPECT_EQ(RunCli("bench frontend --data " + (dir / "nothing").string()), 1);
  EXPECT_EQ(RunCli("inspect --sequence 00"), 2);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ul::frontend

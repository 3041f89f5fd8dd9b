// Tests engine/io/kitti: on the real frames, the reader against the files themselves (point
// counts from file sizes, one label per point, one pose per frame) and the calibration (10-25% of
// points project into image_2; road points land in its lower half); then every bad-input case on
// tiny fabricated files, checking the error code and that the message names the file and fault.
#include "engine/io/kitti.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "engine/io/atomic_file.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::FakeCalibText;
using ::ul::testing::MakeFakeScan;
using ::ul::testing::MakeTempDir;
using ::ul::testing::WriteText;

// ---- Real frames -------------------------------------------------------------------------

TEST(KittiRealTest, FramesMatchTheirFiles) {
  UL_REQUIRE_KITTI_MINI(root);
  for (const char* seq_name : {"00", "02"}) {
    SCOPED_TRACE(seq_name);
    const fs::path seq = root / "sequences" / seq_name;
    auto calib = LoadCalibration(seq / "calib.txt");
    ASSERT_TRUE(calib.ok()) << calib.status().ToString();
    auto poses = LoadPoses(seq / "poses.txt");
    ASSERT_TRUE(poses.ok()) << poses.status().ToString();
    auto times = LoadTimes(seq / "times.txt");
    ASSERT_TRUE(times.ok()) << times.status().ToString();
    EXPECT_EQ(poses->size(), times->size());  // both cover the whole sequence
    ASSERT_GE(poses->size(), 10u);
    // The first pose is about the identity (SuMa poses start at frame 0's camera).
    EXPECT_LT(((*poses)[0] - Eigen::Matrix4d::Identity()).norm(), 1e-3);
    for (int f = 0; f < 10; ++f) {
      const std::string id = ul::testing::FrameId(f);
      SCOPED_TRACE(id);
      auto scene = LoadScene(seq, id, f, *calib, (*poses)[f]);
      ASSERT_TRUE(scene.ok()) << scene.status().ToString();
      const auto bin_bytes = fs::file_size(seq / "velodyne" / (id + ".bin"));
      const auto label_bytes = fs::file_size(seq / "labels" / (id + ".label"));
      EXPECT_EQ(scene->num_file_points, bin_bytes / 16);
      EXPECT_EQ(label_bytes / 4, bin_bytes / 16);  // one label per point
      EXPECT_EQ(scene->points.size() + scene->nonfinite_dropped, scene->num_file_points);
      EXPECT_EQ(scene->labels.size(), scene->points.size());
      EXPECT_EQ(scene->source_index.size(), scene->points.size());
      EXPECT_EQ(scene->image.cols, 1241);
      EXPECT_EQ(scene->image.rows, 376);
      EXPECT_EQ(scene->image.type(), CV_8UC3);
      EXPECT_EQ(scene->T_world_cam0, (*poses)[f]);

      const auto view = ProjectToCamera(*calib, scene->points, scene->image.cols, scene->image.rows);
      const double share = double(view.size()) / double(scene->points.size());
      EXPECT_GT(share, 0.10);
      EXPECT_LT(share, 0.25);
      // SemanticKITTI road (40): below the horizon, so in the lower half of the image.
      size_t road = 0, road_lower = 0;
      for (size_t j = 0; j < view.size(); ++j) {
        EXPECT_GT(view.depth_m[j], 0.0f);
        ASSERT_GE(view.pixel[j].x(), 0.0f);
        ASSERT_LT(view.pixel[j].x(), 1241.0f);
        ASSERT_GE(view.pixel[j].y(), 0.0f);
        ASSERT_LT(view.pixel[j].y(), 376.0f);
        if ((scene->labels[view.point[j]] & 0xFFFF) != 40) continue;
        ++road;
        if (view.pixel[j].y() >= 188.0f) ++road_lower;
      }
      ASSERT_GT(road, 1000u);
      EXPECT_GT(double(road_lower) / double(road), 0.9);
    }
  }
}

TEST(KittiRealTest, ConsecutiveFramesMoveForward) {
  UL_REQUIRE_KITTI_MINI(root);
  auto poses = LoadPoses(root / "sequences" / "00" / "poses.txt");
  ASSERT_TRUE(poses.ok());
  // Camera 0 looks along +z; at ~10 Hz a car moves 0.2..3 m per frame along its own z.
  const Eigen::Matrix4d T_1_0 = RelativeTransform((*poses)[0], (*poses)[1]);
  const Eigen::Vector3d origin0_in_1 = T_1_0.topRightCorner<3, 1>();
  EXPECT_LT(origin0_in_1.z(), -0.2);
  EXPECT_GT(origin0_in_1.z(), -3.0);
  // Round trip i -> j -> i is the identity.
  const Eigen::Matrix4d back = RelativeTransform((*poses)[1], (*poses)[0]) * T_1_0;
  EXPECT_LT((back - Eigen::Matrix4d::Identity()).norm(), 1e-9);
}

// ---- Calibration -------------------------------------------------------------------------

TEST(KittiCalibTest, ParsesFakeRigAndAcceptsTrVeloToCam) {
  const fs::path dir = MakeTempDir("calib");
  for (const char* key : {"Tr", "Tr_velo_to_cam"}) {
    WriteText(dir / "calib.txt", FakeCalibText(true, true, key) + "R0_rect: 1 0 0 0 1 0 0 0 1\n");
    auto calib = LoadCalibration(dir / "calib.txt");
    ASSERT_TRUE(calib.ok()) << calib.status().ToString();
    EXPECT_EQ(calib->P2(0, 0), 32.0);
    EXPECT_EQ(calib->P2(1, 2), 24.0);
    EXPECT_EQ(calib->T_cam0_lidar(2, 0), 1.0);   // lidar x ahead -> camera z
    EXPECT_EQ(calib->T_cam0_lidar(0, 1), -1.0);  // lidar y left -> camera -x
    EXPECT_EQ(calib->T_cam0_lidar(3, 3), 1.0);
  }
  fs::remove_all(dir);
}

TEST(KittiCalibTest, MissingP2OrTrNamesFileAndKey) {
  const fs::path dir = MakeTempDir("calib_keys");
  const fs::path file = dir / "calib.txt";
  WriteText(file, FakeCalibText(/*with_p2=*/false, true));
  auto no_p2 = LoadCalibration(file);
  ASSERT_FALSE(no_p2.ok());
  EXPECT_EQ(no_p2.status().code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(no_p2.status(), file.string());
  EXPECT_MESSAGE_HAS(no_p2.status(), "no P2");

  WriteText(file, FakeCalibText(true, /*with_tr=*/false));
  auto no_tr = LoadCalibration(file);
  ASSERT_FALSE(no_tr.ok());
  EXPECT_MESSAGE_HAS(no_tr.status(), file.string());
  EXPECT_MESSAGE_HAS(no_tr.status(), "no Tr");

  auto missing = LoadCalibration(dir / "nope.txt");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(missing.status(), "nope.txt");
  fs::remove_all(dir);
}

TEST(KittiCalibTest, MalformedNumbersNameLineAndToken) {
  const fs::path dir = MakeTempDir("calib_bad");
  const fs::path file = dir / "calib.txt";
  struct Case {
    std::string text;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {"P0: 1 2 3 4 5 6 7 8 9 10 11 12\nP2: 32 0 32 0 0 3x2 24 0 0 0 1 0\n", "line 2"},
      {"P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 0 -1 0 0 0 0 -1 0 1 0 0 nan\n", "'nan'"},
      {"P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 0 -1 0 0 0 0 -1 0 1 0 0\n", "11 numbers"},
      {"P2 32 0 32 0 0 32 24 0 0 0 1 0\n", "line 1"},
      {"P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 1e999 -1 0 0 0 0 -1 0 1 0 0 0\n", "'1e999'"},
      // A scaled Tr is not a rigid motion.
      {"P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 0 -2 0 0 0 0 -2 0 2 0 0 0\n", "not a rotation"},
      {"P2: 32 0 32 0 0 32 24 0 0 0 0 0\nTr: 0 -1 0 0 0 0 -1 0 1 0 0 0\n", "third row"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    WriteText(file, c.text);
    auto calib = LoadCalibration(file);
    ASSERT_FALSE(calib.ok());
    EXPECT_EQ(calib.status().code(), ErrorCode::kCorruptData);
    EXPECT_MESSAGE_HAS(calib.status(), file.string());
    EXPECT_MESSAGE_HAS(calib.status(), c.expect);
  }
  fs::remove_all(dir);
}

// ---- Poses and times ---------------------------------------------------------------------

TEST(KittiPosesTest, ParsesRowsAndSkipsBlankLines) {
  const fs::path dir = MakeTempDir("poses");
  WriteText(dir / "poses.txt", "1 0 0 1.5 0 1 0 -2 0 0 1 3e1\n\n  \n+1 0 0 0 0 1 0 0 0 0 1 7\r\n");
  auto poses = LoadPoses(dir / "poses.txt");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[0](0, 3), 1.5);
  EXPECT_EQ((*poses)[0](1, 3), -2.0);
  EXPECT_EQ((*poses)[0](2, 3), 30.0);
  EXPECT_EQ((*poses)[0](3, 3), 1.0);
  EXPECT_EQ((*poses)[1](2, 3), 7.0);
  fs::remove_all(dir);
}

TEST(KittiPosesTest, MalformedRowNamesFileLineAndToken) {
  const fs::path dir = MakeTempDir("poses_bad");
  const fs::path file = dir / "poses.txt";
  // Line 3 (after a blank line): the real line number, not the pose count.
  WriteText(file, "1 0 0 0 0 1 0 0 0 0 1 0\n\n1 0 0 0 0 1 0 0 0 0 1 0.5.1\n");
  auto bad = LoadPoses(file);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(bad.status(), file.string());
  EXPECT_MESSAGE_HAS(bad.status(), "line 3");
  EXPECT_MESSAGE_HAS(bad.status(), "'0.5.1'");

  WriteText(file, "1 0 0 0 0 1 0 0 0 0 1\n");
  auto short_row = LoadPoses(file);
  ASSERT_FALSE(short_row.ok());
  EXPECT_MESSAGE_HAS(short_row.status(), "11 numbers; expected 12");
  fs::remove_all(dir);
}

TEST(KittiTimesTest, ParsesAndRejectsMalformed) {
  const fs::path dir = MakeTempDir("times");
  const fs::path file = dir / "times.txt";
  WriteText(file, "0.000000e+00\n1.036868e-01\n");
  auto times = LoadTimes(file);
  ASSERT_TRUE(times.ok()) << times.status().ToString();
  ASSERT_EQ(times->size(), 2u);
  EXPECT_DOUBLE_EQ((*times)[1], 0.1036868);
  WriteText(file, "0.0\n0.1 0.2\n");
  auto two = LoadTimes(file);
  ASSERT_FALSE(two.ok());
  EXPECT_MESSAGE_HAS(two.status(), "line 2");
  WriteText(file, "0.0\nabc\n");
  auto word = LoadTimes(file);
  ASSERT_FALSE(word.ok());
  EXPECT_MESSAGE_HAS(word.status(), "'abc'");
  EXPECT_MESSAGE_HAS(word.status(), file.string());
  fs::remove_all(dir);
}

// ---- Scans and labels --------------------------------------------------------------------

TEST(KittiScanTest, TruncatedScanNamesSizeAndRule) {
  const fs::path dir = MakeTempDir("scan_trunc");
  const fs::path bin = dir / "000000.bin";
  const auto scan = MakeFakeScan();
  ul::testing::WriteBytes(bin, scan.points.data(), 3 * sizeof(LidarPoint) + 7);
  Scene scene;
  const Status s = LoadScan(bin, &scene);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(s, bin.string());
  EXPECT_MESSAGE_HAS(s, "55 bytes");
  EXPECT_MESSAGE_HAS(s, "multiple of 16");
  fs::remove_all(dir);
}

TEST(KittiScanTest, EmptyAndMissingScans) {
  const fs::path dir = MakeTempDir("scan_empty");
  const fs::path bin = dir / "000000.bin";
  WriteText(bin, "");
  Scene scene;
  const Status empty = LoadScan(bin, &scene);
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(empty, bin.string());
  EXPECT_MESSAGE_HAS(empty, "empty");
  const Status missing = LoadScan(dir / "000001.bin", &scene);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(missing, "000001.bin");
  fs::remove_all(dir);
}

TEST(KittiScanTest, NonFinitePointsAreDroppedAndCounted) {
  const fs::path dir = MakeTempDir("scan_nan");
  const fs::path bin = dir / "000000.bin";
  auto scan = MakeFakeScan();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  scan.points[0].x = nan;
  scan.points[5].y = inf;
  scan.points[99].z = -inf;
  scan.points[50].reflectance = nan;  // reflectance does not make a point unusable
  ul::testing::WriteScan(bin, scan.points);
  Scene scene;
  ASSERT_TRUE(LoadScan(bin, &scene).ok());
  EXPECT_EQ(scene.num_file_points, 100u);
  EXPECT_EQ(scene.nonfinite_dropped, 3u);
  ASSERT_EQ(scene.points.size(), 97u);
  ASSERT_EQ(scene.source_index.size(), 97u);
  EXPECT_EQ(scene.source_index[0], 1u);
  EXPECT_EQ(scene.source_index[3], 4u);
  EXPECT_EQ(scene.source_index[4], 6u);
  EXPECT_EQ(scene.source_index.back(), 98u);
  for (size_t i = 0; i < scene.points.size(); ++i) {
    EXPECT_EQ(scene.points[i].x, scan.points[scene.source_index[i]].x);
  }

  // All non-finite: nothing usable is an error, not an empty scene.
  for (auto& p : scan.points) p.x = nan;
  ul::testing::WriteScan(bin, scan.points);
  const Status all_bad = LoadScan(bin, &scene);
  ASSERT_FALSE(all_bad.ok());
  EXPECT_MESSAGE_HAS(all_bad, "none is finite");
  fs::remove_all(dir);
}

TEST(KittiLabelsTest, CountMismatchNamesFileAndCounts) {
  const fs::path dir = MakeTempDir("labels");
  const fs::path file = dir / "000000.label";
  ul::testing::WriteLabelsRaw(file, std::vector<uint32_t>(99, 40));
  auto bad = LoadLabels(file, 100);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(bad.status(), file.string());
  EXPECT_MESSAGE_HAS(bad.status(), "396 bytes");
  EXPECT_MESSAGE_HAS(bad.status(), "100 uint32 labels");
  WriteText(file, "abcdefg");  // not even whole uint32s
  EXPECT_FALSE(LoadLabels(file, 1).ok());
  ul::testing::WriteLabelsRaw(file, {1, 2, 3});
  auto good = LoadLabels(file, 3);
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(*good, (std::vector<uint32_t>{1, 2, 3}));
  fs::remove_all(dir);
}

// ---- Whole scenes ------------------------------------------------------------------------

class FakeSceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = MakeTempDir("scene");
    seq_ = ul::testing::WriteFakeSequence(root_, "00", 2);
    auto calib = LoadCalibration(seq_ / "calib.txt");
    ASSERT_TRUE(calib.ok()) << calib.status().ToString();
    calib_ = *calib;
  }
  void TearDown() override { fs::remove_all(root_); }
  Result<Scene> Load(const SceneParts& parts = {}) {
    return LoadScene(seq_, "000001", 1, calib_, Eigen::Matrix4d::Identity(), parts);
  }
  fs::path root_, seq_;
  Calibration calib_;
};

TEST_F(FakeSceneTest, LoadsAndProjectsExactly) {
  auto scene = Load();
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_EQ(scene->sequence, "00");
  EXPECT_EQ(scene->frame, "000001");
  EXPECT_EQ(scene->frame_index, 1u);
  EXPECT_EQ(scene->image.cols, ul::testing::kFakeWidth);
  EXPECT_EQ(scene->image.rows, ul::testing::kFakeHeight);
  ASSERT_EQ(scene->labels.size(), ul::testing::kFakePoints);
  const auto view = ProjectToCamera(scene->calib, scene->points, scene->image.cols, scene->image.rows);
  ASSERT_EQ(view.size(), ul::testing::kFakeInView);
  // First road point: lidar (4, 0.5, -1.7) -> camera (-0.5, 1.7, 4) -> pixel (28, 37.6).
  EXPECT_EQ(view.point[0], 0u);
  EXPECT_NEAR(view.pixel[0].x(), 28.0f, 1e-4f);
  EXPECT_NEAR(view.pixel[0].y(), 37.6f, 1e-4f);
  EXPECT_NEAR(view.depth_m[0], 4.0f, 1e-5f);
  EXPECT_NEAR(view.xyz_cam0[0].y(), 1.7f, 1e-5f);
}

TEST_F(FakeSceneTest, PartsSkipImageAndLabels) {
  std::filesystem::remove(seq_ / "image_2" / "000001.png");
  auto scene = Load(SceneParts{.image = false, .labels = false});
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_TRUE(scene->image.empty());
  EXPECT_TRUE(scene->labels.empty());
  EXPECT_EQ(scene->points.size(), ul::testing::kFakePoints);
}

TEST_F(FakeSceneTest, MissingImageIsNotFound) {
  std::filesystem::remove(seq_ / "image_2" / "000001.png");
  auto scene = Load();
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(scene.status(), (seq_ / "image_2" / "000001.png").string());
}

TEST_F(FakeSceneTest, UndecodableImageIsCorrupt) {
  const fs::path png = seq_ / "image_2" / "000001.png";
  auto bytes = ReadFile(png);
  ASSERT_TRUE(bytes.ok());
  for (const std::string& garbage : {std::string("not a png at all"), bytes->substr(0, 40)}) {
    WriteText(png, garbage);
    auto scene = Load();
    ASSERT_FALSE(scene.ok());
    EXPECT_EQ(scene.status().code(), ErrorCode::kCorruptData);
    EXPECT_MESSAGE_HAS(scene.status(), png.string());
    EXPECT_MESSAGE_HAS(scene.status(), "cannot be decoded");
  }
}

TEST_F(FakeSceneTest, LabelCountMismatchFailsTheScene) {
  ul::testing::WriteLabelsRaw(seq_ / "labels" / "000001.label", std::vector<uint32_t>(101, 40));
  auto scene = Load();
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(scene.status(), "000001.label");
}

TEST_F(FakeSceneTest, LabelsFollowDroppedPoints) {
  auto scan = MakeFakeScan();
  scan.points[0].x = std::numeric_limits<float>::quiet_NaN();  // a road point
  ul::testing::WriteScan(seq_ / "velodyne" / "000001.bin", scan.points);
  auto scene = Load();
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  ASSERT_EQ(scene->labels.size(), ul::testing::kFakePoints - 1);
  for (size_t i = 0; i < scene->labels.size(); ++i) {
    EXPECT_EQ(scene->labels[i], scan.labels[scene->source_index[i]]);
  }
}

}  // namespace
}  // namespace ul::io

// Tests engine/io/kitti on the real frames: point count from the file size, one label per
// point, and 10-25% of the points projecting into image_2 with P2 * Tr.
#include <gtest/gtest.h>

#include <filesystem>

#include "engine/io/kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {

TEST(KittiSmokeTest, LoadsFrameAndProjects) {
  UL_REQUIRE_KITTI_MINI(root);
  const auto seq = root / "sequences" / "00";
  auto calib = LoadCalibration(seq / "calib.txt");
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  auto poses = LoadPoses(seq / "poses.txt");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  auto scene = LoadScene(seq, "000000", 0, *calib, (*poses)[0]);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_EQ(scene->num_file_points,
            std::filesystem::file_size(seq / "velodyne" / "000000.bin") / 16);
  EXPECT_EQ(scene->labels.size(), scene->points.size());
  const auto view = ProjectToCamera(*calib, scene->points, scene->image.cols, scene->image.rows);
  const double share = double(view.size()) / double(scene->points.size());
  EXPECT_GT(share, 0.10);
  EXPECT_LT(share, 0.25);
}

}  // namespace
}  // namespace ul::io

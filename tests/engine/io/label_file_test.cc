// Tests engine/io/label_file: a written .label file reads back bit for bit through LoadLabels;
// expansion to full length puts each prediction at its file position (via source_index) and 0
// everywhere else (out of view, dropped NaN points, ignore), checked on the fabricated scan and
// against the ground truth of a real frame; and bad arguments are errors naming the value.
#include "engine/io/label_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <limits>
#include <random>

#include "engine/io/dataset.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::MakeTempDir;

TEST(LabelFileTest, WritesAtomicallyAndReadsBack) {
  const fs::path out = MakeTempDir("label_write");
  const fs::path path = LabelOutputPath(out, "00", "000042");
  EXPECT_EQ(path, out / "sequences" / "00" / "labels" / "000042.label");
  std::mt19937 rng(7);
  std::vector<uint32_t> labels(12345);
  for (auto& l : labels) l = rng();
  ASSERT_TRUE(WriteLabelFile(path, labels).ok());
  EXPECT_EQ(fs::file_size(path), labels.size() * 4);
  auto back = LoadLabels(path, labels.size());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, labels);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(path.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);  // no temporary left behind
  fs::remove_all(out);
}

TEST(LabelFileTest, ExpandsToFilePositionsWithZeroElsewhere) {
  auto map = ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  const fs::path root = MakeTempDir("label_expand");
  const fs::path seq_dir = ul::testing::WriteFakeSequence(root, "00", 1);
  auto scan = ul::testing::MakeFakeScan();
  scan.points[2].x = std::numeric_limits<float>::quiet_NaN();  // a road point, dropped
  ul::testing::WriteScan(seq_dir / "velodyne" / "000000.bin", scan.points);
  auto seq = Sequence::Open(seq_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  auto scene = seq->LoadFrame(0);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  const CameraView view = ProjectToCamera(scene->calib, scene->points, scene->image.cols,
                                          scene->image.rows);
  ASSERT_EQ(view.size(), ul::testing::kFakeInView - 1);
  std::vector<int> classes(view.size());
  for (size_t j = 0; j < view.size(); ++j) classes[j] = map->ClassOf(scene->labels[view.point[j]]);
  classes[0] = ClassMap::kIgnore;  // file point 0
  auto full = ExpandToFilePoints(*scene, view.point, classes, *map);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  ASSERT_EQ(full->size(), ul::testing::kFakePoints);
  EXPECT_EQ((*full)[0], 0u);  // ignore
  EXPECT_EQ((*full)[1], 40u);
  EXPECT_EQ((*full)[2], 0u);  // dropped NaN point
  EXPECT_EQ((*full)[3], 40u);
  for (size_t i = ul::testing::kFakeRoadInView; i < ul::testing::kFakeInView; ++i) {
    EXPECT_EQ((*full)[i], 50u) << i;  // wall, instance bits not written
  }
  for (size_t i = ul::testing::kFakeInView; i < ul::testing::kFakePoints; ++i) {
    EXPECT_EQ((*full)[i], 0u) << i;  // behind the camera
  }
  fs::remove_all(root);
}

TEST(LabelFileTest, ExpansionOfRealFrameRoundTripsGroundTruth) {
  UL_REQUIRE_KITTI_MINI(root);
  auto map = ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok());
  auto seq = Sequence::Open(root / "sequences" / "02");
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  auto scene = seq->LoadFrame(5);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  const CameraView view = ProjectToCamera(scene->calib, scene->points, scene->image.cols,
                                          scene->image.rows);
  std::vector<int> classes(view.size());
  for (size_t j = 0; j < view.size(); ++j) classes[j] = map->ClassOf(scene->labels[view.point[j]]);
  auto full = ExpandToFilePoints(*scene, view.point, classes, *map);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  const fs::path out = MakeTempDir("label_real");
  const fs::path path = LabelOutputPath(out, scene->sequence, scene->frame);
  ASSERT_TRUE(WriteLabelFile(path, *full).ok());
  auto back = LoadLabels(path, scene->num_file_points);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  auto truth = LoadLabels(seq->LabelPath(5), scene->num_file_points);
  ASSERT_TRUE(truth.ok());
  std::vector<bool> in_view(scene->num_file_points, false);
  for (uint32_t p : view.point) in_view[scene->source_index[p]] = true;
  size_t written = 0;
  for (size_t i = 0; i < back->size(); ++i) {
    const int k = map->ClassOf((*truth)[i]);
    const uint32_t want = in_view[i] && k != ClassMap::kIgnore ? map->output_id(k) : 0u;
    ASSERT_EQ((*back)[i], want) << "file point " << i;
    written += want != 0;
  }
  EXPECT_GT(written, 10000u);
  fs::remove_all(out);
}

TEST(LabelFileTest, BadArgumentsAreErrors) {
  auto map = ClassMap::Load("paper7");
  ASSERT_TRUE(map.ok());
  Scene scene;
  scene.sequence = "00";
  scene.frame = "000001";
  scene.points.resize(3);
  scene.source_index = {0, 2, 3};
  scene.num_file_points = 4;
  const std::vector<uint32_t> pts = {0, 2};
  auto mismatch = ExpandToFilePoints(scene, pts, std::vector<int>{1}, *map);
  ASSERT_FALSE(mismatch.ok());
  EXPECT_EQ(mismatch.status().code(), ErrorCode::kInvalidArgument);
  auto out_of_range = ExpandToFilePoints(scene, std::vector<uint32_t>{3}, std::vector<int>{1}, *map);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_NE(out_of_range.status().message().find("point index 3"), std::string::npos);
  auto repeated =
      ExpandToFilePoints(scene, std::vector<uint32_t>{1, 1}, std::vector<int>{1, 2}, *map);
  ASSERT_FALSE(repeated.ok());
  EXPECT_NE(repeated.status().message().find("twice"), std::string::npos);
  auto bad_class = ExpandToFilePoints(scene, pts, std::vector<int>{1, 7}, *map);
  ASSERT_FALSE(bad_class.ok());
  EXPECT_NE(bad_class.status().message().find("class index 7"), std::string::npos);
  auto ok = ExpandToFilePoints(scene, pts, std::vector<int>{6, 0}, *map);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(*ok, (std::vector<uint32_t>{7, 0, 0, 1}));  // file points 0 and 3
}

}  // namespace
}  // namespace ul::io

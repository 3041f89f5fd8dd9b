// Tests engine/io/dataset_summary: exact tallies on the fabricated sequence (every count is known
// from its geometry), a bad frame recorded with its file and fault while the rest is tallied,
// sanity checks that fail for a wrong Tr, parallel results equal to one thread, and the real
// sequences passing both calibration checks.
#include "engine/io/dataset_summary.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::MakeTempDir;
using ::ul::testing::WriteText;

class SummaryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto map = ClassMap::Load("semantickitti");
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    map_ = *map;
    root_ = MakeTempDir("summary");
    seq_dir_ = ul::testing::WriteFakeSequence(root_, "00", 3);
  }
  void TearDown() override { fs::remove_all(root_); }
  SequenceSummary Summarize(int threads = 0) {
    auto seq = Sequence::Open(seq_dir_);
    EXPECT_TRUE(seq.ok()) << seq.status().ToString();
    SummaryOptions options;
    options.max_threads = threads;
    return SummarizeSequence(*seq, map_, options);
  }
  int K(const char* name) { return *map_.FindClass(name); }

  ClassMap map_;
  fs::path root_, seq_dir_;
};

TEST_F(SummaryTest, ExactTalliesOnFabricatedFrames) {
  const SequenceSummary s = Summarize();
  EXPECT_EQ(s.name, "00");
  EXPECT_EQ(s.num_frames, 3u);
  EXPECT_EQ(s.frames_ok, 3u);
  EXPECT_TRUE(s.bad_frames.empty());
  EXPECT_TRUE(s.has_times);
  EXPECT_EQ(s.image_width, ul::testing::kFakeWidth);
  EXPECT_EQ(s.image_height, ul::testing::kFakeHeight);
  EXPECT_FALSE(s.image_size_varies);
  EXPECT_EQ(s.points_min, 100u);
  EXPECT_EQ(s.points_max, 100u);
  EXPECT_EQ(s.points_median, 100.0);
  EXPECT_EQ(s.finite_points, 300u);
  EXPECT_EQ(s.in_view_points, 3 * ul::testing::kFakeInView);
  EXPECT_DOUBLE_EQ(s.in_view_fraction(), 0.2);
  EXPECT_EQ(s.labelled_frames, 3u);
  EXPECT_EQ(s.labelled_points, 300u);
  EXPECT_EQ(s.labelled_in_view, 60u);
  EXPECT_EQ(s.class_points[K("tarmac")], 36u);
  EXPECT_EQ(s.class_points[K("wall")], 24u);  // raw 50 with instance ids
  EXPECT_EQ(s.class_points[K("foliage")], 210u);
  EXPECT_EQ(s.class_points[K("vehicle")], 0u);
  EXPECT_EQ(s.ignore_points, 30u);
  EXPECT_EQ(s.class_points_in_view[K("tarmac")], 36u);
  EXPECT_EQ(s.class_points_in_view[K("wall")], 24u);
  EXPECT_EQ(s.class_points_in_view[K("foliage")], 0u);
  EXPECT_EQ(s.ignore_in_view, 0u);
  ASSERT_EQ(s.road_class, std::optional<int>(K("tarmac")));
  EXPECT_EQ(s.road_in_view, 36u);
  EXPECT_EQ(s.road_in_lower_half, 36u);
  EXPECT_EQ(s.in_view_check(), std::optional<bool>(true));
  EXPECT_EQ(s.road_check(), std::optional<bool>(true));
}

TEST_F(SummaryTest, BadFrameIsRecordedAndTheRestTallied) {
  const fs::path bin = seq_dir_ / "velodyne" / "000001.bin";
  WriteText(bin, std::string(33, 'x'));  // truncated
  // Another size than the first image's: a bad frame too (one calibration, one image size).
  ul::testing::WritePng(seq_dir_ / "image_2" / "000002.png", 80, 40);
  const SequenceSummary s = Summarize();
  EXPECT_EQ(s.num_frames, 3u);
  EXPECT_EQ(s.frames_ok, 1u);
  ASSERT_EQ(s.bad_frames.size(), 2u);
  EXPECT_EQ(s.bad_frames[0].frame, "000001");
  EXPECT_NE(s.bad_frames[0].message.find(bin.string()), std::string::npos)
      << s.bad_frames[0].message;
  EXPECT_NE(s.bad_frames[0].message.find("multiple of 16"), std::string::npos);
  EXPECT_EQ(s.bad_frames[1].frame, "000002");
  EXPECT_NE(s.bad_frames[1].message.find("is 80x40 but the sequence's first image"), std::string::npos)
      << s.bad_frames[1].message;
  EXPECT_EQ(s.finite_points, 100u);
  EXPECT_FALSE(s.image_size_varies);
  EXPECT_EQ(s.image_width, ul::testing::kFakeWidth);
}

// When the first image cannot be read as a PNG there is no size to hold the others to: that
// frame fails, and the summary still notes that the good frames' sizes differ.
TEST_F(SummaryTest, ImageSizesVaryWhenTheFirstImageIsUnreadable) {
  WriteText(seq_dir_ / "image_2" / "000000.png", "not a picture");
  ul::testing::WritePng(seq_dir_ / "image_2" / "000002.png", 80, 40);
  const SequenceSummary s = Summarize();
  EXPECT_EQ(s.frames_ok, 2u);
  ASSERT_EQ(s.bad_frames.size(), 1u);
  EXPECT_EQ(s.bad_frames[0].frame, "000000");
  EXPECT_TRUE(s.image_size_varies);
}

TEST_F(SummaryTest, NonFinitePointsAreCountedNotFatal) {
  auto scan = ul::testing::MakeFakeScan();
  scan.points[99].y = std::numeric_limits<float>::infinity();
  ul::testing::WriteScan(seq_dir_ / "velodyne" / "000000.bin", scan.points);
  const SequenceSummary s = Summarize();
  EXPECT_TRUE(s.bad_frames.empty());
  EXPECT_EQ(s.nonfinite_dropped, 1u);
  EXPECT_EQ(s.file_points, 300u);
  EXPECT_EQ(s.finite_points, 299u);
}

TEST_F(SummaryTest, ChecksFailForWrongCalibration) {
  // Tr looking backwards: the 80 points behind the car come into view (80%), no road point.
  WriteText(seq_dir_ / "calib.txt",
            "P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 0 1 0 0 0 0 -1 0 -1 0 0 0\n");
  const SequenceSummary backwards = Summarize();
  EXPECT_EQ(backwards.in_view_points, 3u * 80u);
  EXPECT_EQ(backwards.in_view_check(), std::optional<bool>(false));
  EXPECT_EQ(backwards.road_check(), std::nullopt);
  // Tr upside down: the same 20% in view, but the road lands in the upper half.
  WriteText(seq_dir_ / "calib.txt",
            "P2: 32 0 32 0 0 32 24 0 0 0 1 0\nTr: 0 1 0 0 0 0 1 0 1 0 0 0\n");
  const SequenceSummary flipped = Summarize();
  EXPECT_EQ(flipped.in_view_check(), std::optional<bool>(true));
  EXPECT_EQ(flipped.road_in_view, 36u);
  EXPECT_EQ(flipped.road_in_lower_half, 0u);
  EXPECT_EQ(flipped.road_check(), std::optional<bool>(false));
}

TEST_F(SummaryTest, MaxFramesAndMissingLabels) {
  fs::remove_all(seq_dir_ / "labels");
  auto seq = Sequence::Open(seq_dir_);
  ASSERT_TRUE(seq.ok());
  SummaryOptions options;
  options.max_frames = 2;
  const SequenceSummary s = SummarizeSequence(*seq, map_, options);
  EXPECT_EQ(s.num_frames, 2u);
  EXPECT_EQ(s.frames_ok, 2u);
  EXPECT_EQ(s.labelled_frames, 0u);
  EXPECT_EQ(s.road_check(), std::nullopt);
  EXPECT_EQ(s.in_view_check(), std::optional<bool>(true));
}

TEST_F(SummaryTest, ParallelEqualsOneThreadWithBadFrames) {
  // 150 frames: more than one chunk (64 frames per thread) at 1 and 2 threads.
  seq_dir_ = ul::testing::WriteFakeSequence(root_, "01", 150);
  WriteText(seq_dir_ / "velodyne" / "000002.bin", "");
  WriteText(seq_dir_ / "velodyne" / "000131.bin", "xyz");
  fs::remove(seq_dir_ / "image_2" / "000070.png");
  const SequenceSummary one = Summarize(1);
  ASSERT_EQ(one.bad_frames.size(), 3u);
  EXPECT_EQ(one.bad_frames[0].frame, "000002");
  EXPECT_EQ(one.bad_frames[1].frame, "000070");
  EXPECT_EQ(one.bad_frames[2].frame, "000131");
  EXPECT_EQ(one.frames_ok, 147u);
  EXPECT_EQ(one.in_view_points, 147u * ul::testing::kFakeInView);
  EXPECT_EQ(Summarize(2), one);
  EXPECT_EQ(Summarize(3), one);
  EXPECT_EQ(Summarize(0), one);
}

TEST(SummaryRealTest, RealSequencesPassTheChecksAndParallelEqualsOneThread) {
  UL_REQUIRE_KITTI_MINI(root);
  auto map = ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok());
  auto dataset = Dataset::Open(root);
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  for (const Sequence& seq : dataset->sequences()) {
    SCOPED_TRACE(seq.name());
    SummaryOptions options;
    options.max_threads = 1;
    const SequenceSummary one = SummarizeSequence(seq, *map, options);
    EXPECT_EQ(one.frames_ok, 10u);
    EXPECT_EQ(one.image_width, 1241);
    EXPECT_EQ(one.image_height, 376);
    EXPECT_GT(one.points_min, 100000u);
    EXPECT_LE(one.points_min, one.points_median);
    EXPECT_LE(one.points_median, one.points_max);
    EXPECT_EQ(one.labelled_points, one.finite_points);
    EXPECT_EQ(one.in_view_check(), std::optional<bool>(true)) << one.in_view_fraction();
    EXPECT_EQ(one.road_check(), std::optional<bool>(true));
    // Class shares from PROVENANCE.md: road + parking + sidewalk + lane-marking.
    const double tarmac = double(one.class_points[*map->FindClass("tarmac")]) /
                          double(one.labelled_points);
    EXPECT_NEAR(tarmac, seq.name() == "00" ? 0.489 : 0.529, 0.01);
    options.max_threads = 2;
    EXPECT_EQ(SummarizeSequence(seq, *map, options), one);
  }
}

}  // namespace
}  // namespace ul::io

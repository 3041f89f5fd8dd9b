// Tests engine/io/dataset: lazy enumeration (ids from the velodyne listing, poses by frame
// number), the real sequences 00 and 02 (one pose per frame, frames match their files), and the
// opening errors (missing root / sequences/ / calib, short poses.txt) naming the file and counts.
#include "engine/io/dataset.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::MakeTempDir;
using ::ul::testing::WriteFakeSequence;
using ::ul::testing::WriteText;

TEST(DatasetRealTest, OpensBothSequencesWithOnePosePerFrame) {
  UL_REQUIRE_KITTI_MINI(root);
  auto dataset = Dataset::Open(root);
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  ASSERT_EQ(dataset->sequences().size(), 2u);
  EXPECT_EQ(dataset->num_frames(), 20u);
  for (const Sequence& seq : dataset->sequences()) {
    SCOPED_TRACE(seq.name());
    ASSERT_EQ(seq.size(), 10u);
    EXPECT_EQ(seq.frame_id(0), "000000");
    EXPECT_EQ(seq.frame_id(9), "000009");
    EXPECT_TRUE(seq.has_times());
    auto all_poses = LoadPoses(seq.dir() / "poses.txt");
    ASSERT_TRUE(all_poses.ok());
    for (size_t i = 0; i < seq.size(); ++i) {
      EXPECT_EQ(seq.pose_row(i), i);
      EXPECT_EQ(seq.pose(i), (*all_poses)[i]);
    }
    // 10 Hz: times.txt rows 0..9 are ~0.1 s apart.
    EXPECT_NEAR(*seq.time_s(9) - *seq.time_s(0), 0.93, 0.1);
    auto scene = seq.LoadFrame(3);
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    EXPECT_EQ(scene->sequence, seq.name());
    EXPECT_EQ(scene->frame, "000003");
    EXPECT_EQ(scene->num_file_points, fs::file_size(seq.ScanPath(3)) / 16);
    EXPECT_EQ(scene->labels.size(), scene->points.size());
    EXPECT_EQ(scene->T_world_cam0, seq.pose(3));
    EXPECT_EQ(scene->time_s, seq.time_s(3));
  }
  auto only02 = Dataset::Open(root, std::vector<std::string>{"02"});
  ASSERT_TRUE(only02.ok());
  ASSERT_EQ(only02->sequences().size(), 1u);
  EXPECT_EQ(only02->sequences()[0].name(), "02");
  EXPECT_NE(only02->Find("02"), nullptr);
  EXPECT_EQ(only02->Find("00"), nullptr);
}

TEST(DatasetTest, EnumeratesLazilyWithoutReadingFrames) {
  // 3,000 frames whose scans are empty files: opening reads none of them, so it succeeds, and
  // only loading a frame reports its fault. (The bench dataset_bench.cc times 100,000 frames.)
  const fs::path root = MakeTempDir("lazy");
  const fs::path seq_dir = WriteFakeSequence(root, "07", 1);
  constexpr size_t kFrames = 3000;
  for (size_t i = 1; i < kFrames; ++i) {
    WriteText(seq_dir / "velodyne" / (ul::testing::FrameId(i) + ".bin"), "");
  }
  WriteText(seq_dir / "poses.txt", ul::testing::FakePosesText(kFrames));
  fs::remove(seq_dir / "times.txt");
  auto dataset = Dataset::Open(root);
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  const Sequence& seq = dataset->sequences()[0];
  ASSERT_EQ(seq.size(), kFrames);
  EXPECT_FALSE(seq.has_times());
  EXPECT_FALSE(seq.time_s(0).has_value());
  EXPECT_EQ(seq.frame_id(2999), "002999");
  EXPECT_EQ(seq.Find("001234"), std::optional<size_t>(1234));
  EXPECT_FALSE(seq.Find("1234").has_value());  // same number, other spelling
  EXPECT_FALSE(seq.Find("009999").has_value());
  EXPECT_EQ(seq.pose(2999)(2, 3), 2999.0);
  EXPECT_TRUE(seq.LoadFrame(0).ok());
  auto empty = seq.LoadFrame(1, SceneParts{.image = false, .labels = false});
  ASSERT_FALSE(empty.ok());
  EXPECT_MESSAGE_HAS(empty.status(), "000001.bin");
  auto out_of_range = seq.LoadFrame(kFrames);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_EQ(out_of_range.status().code(), ErrorCode::kInvalidArgument);
  fs::remove_all(root);
}

TEST(DatasetTest, FramesSortNumericallyAndUseTheirPoseRow) {
  // KITTI numbering: a folder holding frames 8, 9, 10 (unpadded) uses poses rows 8, 9, 10.
  const fs::path root = MakeTempDir("numeric");
  const fs::path seq_dir = WriteFakeSequence(root, "00", 1);
  fs::remove_all(seq_dir / "velodyne");
  const auto scan = ul::testing::MakeFakeScan();
  for (const char* id : {"10", "9", "8"}) {
    ul::testing::WriteScan(seq_dir / "velodyne" / (std::string(id) + ".bin"), scan.points);
  }
  fs::remove(seq_dir / "times.txt");
  WriteText(seq_dir / "poses.txt", ul::testing::FakePosesText(11));
  WriteText(seq_dir / "velodyne" / "README.txt", "not a scan");  // other files are ignored
  auto seq = Sequence::Open(seq_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  ASSERT_EQ(seq->frame_ids(), (std::vector<std::string>{"8", "9", "10"}));
  EXPECT_EQ(seq->pose_row(2), 10u);
  EXPECT_EQ(seq->pose(0)(2, 3), 8.0);
  EXPECT_EQ(seq->pose(2)(2, 3), 10.0);

  // Frame 10 needs 11 rows: 10 rows is too short, and the message gives both counts.
  WriteText(seq_dir / "poses.txt", ul::testing::FakePosesText(10));
  auto short_poses = Sequence::Open(seq_dir);
  ASSERT_FALSE(short_poses.ok());
  EXPECT_MESSAGE_HAS(short_poses.status(), "needs 11");
  EXPECT_MESSAGE_HAS(short_poses.status(), "has 10 rows");

  // Non-numeric ids sort by name and use their position.
  fs::remove_all(seq_dir / "velodyne");
  for (const char* id : {"b", "a", "c"}) {
    ul::testing::WriteScan(seq_dir / "velodyne" / (std::string(id) + ".bin"), scan.points);
  }
  auto named = Sequence::Open(seq_dir);
  ASSERT_TRUE(named.ok()) << named.status().ToString();
  EXPECT_EQ(named->frame_ids(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(named->pose_row(2), 2u);

  // Two spellings of one number would share a pose.
  fs::remove_all(seq_dir / "velodyne");
  for (const char* id : {"0001", "1"}) {
    ul::testing::WriteScan(seq_dir / "velodyne" / (std::string(id) + ".bin"), scan.points);
  }
  auto clash = Sequence::Open(seq_dir);
  ASSERT_FALSE(clash.ok());
  EXPECT_MESSAGE_HAS(clash.status(), "same number");
  fs::remove_all(root);
}

TEST(DatasetTest, PosesShorterThanFrameListNamesFileAndCounts) {
  const fs::path root = MakeTempDir("short_poses");
  const fs::path seq_dir = WriteFakeSequence(root, "00", 4);
  WriteText(seq_dir / "poses.txt", ul::testing::FakePosesText(3));
  auto dataset = Dataset::Open(root);
  ASSERT_FALSE(dataset.ok());
  EXPECT_EQ(dataset.status().code(), ErrorCode::kCorruptData);
  EXPECT_MESSAGE_HAS(dataset.status(), (seq_dir / "poses.txt").string());
  EXPECT_MESSAGE_HAS(dataset.status(), "has 3 rows");
  EXPECT_MESSAGE_HAS(dataset.status(), "4 frames");

  WriteText(seq_dir / "poses.txt", ul::testing::FakePosesText(4));
  WriteText(seq_dir / "times.txt", "0\n0.1\n");
  auto short_times = Dataset::Open(root);
  ASSERT_FALSE(short_times.ok());
  EXPECT_MESSAGE_HAS(short_times.status(), (seq_dir / "times.txt").string());
  EXPECT_MESSAGE_HAS(short_times.status(), "has 2 rows");
  fs::remove_all(root);
}

// A bulk run opens what it can: a sequence whose calib.txt or poses.txt is bad, or that has no
// scan folder, is left out and described (its frames listed in Sequence's order, for the
// report); Open proper still fails on it.
TEST(DatasetTest, OpenSkippingBadSequencesDescribesThem) {
  const fs::path root = MakeTempDir("skip_bad");
  WriteFakeSequence(root, "00", 2);
  const fs::path s01 = WriteFakeSequence(root, "01", 3);
  WriteText(s01 / "calib.txt", ::ul::testing::FakeCalibText(/*with_p2=*/false));
  for (const char* id : {"000009", "000010"}) {  // numeric order: 9 before 10
    ::ul::testing::WriteScan(s01 / "velodyne" / (std::string(id) + ".bin"),
                             ::ul::testing::MakeFakeScan().points);
  }
  const fs::path s02 = WriteFakeSequence(root, "02", 1);
  WriteText(s02 / "poses.txt", "1 0 0\n");
  fs::create_directories(root / "sequences" / "03");  // no velodyne/
  WriteFakeSequence(root, "04", 1);

  EXPECT_FALSE(Dataset::Open(root).ok());
  std::vector<SequenceFailure> failures;
  auto dataset = Dataset::OpenSkippingBadSequences(root, std::nullopt, &failures);
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  ASSERT_EQ(dataset->sequences().size(), 2u);
  EXPECT_EQ(dataset->sequences()[0].name(), "00");
  EXPECT_EQ(dataset->sequences()[1].name(), "04");
  EXPECT_EQ(dataset->num_frames(), 3u);
  ASSERT_EQ(failures.size(), 3u);
  EXPECT_EQ(failures[0].name, "01");
  EXPECT_EQ(failures[0].frame_ids,
            (std::vector<std::string>{"000000", "000001", "000002", "000009", "000010"}));
  EXPECT_MESSAGE_HAS(failures[0].status, "calib.txt");
  EXPECT_MESSAGE_HAS(failures[0].status, "no P2 line");
  EXPECT_EQ(failures[1].name, "02");
  EXPECT_EQ(failures[1].frame_ids, std::vector<std::string>{"000000"});
  EXPECT_MESSAGE_HAS(failures[1].status, "poses.txt");
  EXPECT_EQ(failures[2].name, "03");
  EXPECT_TRUE(failures[2].frame_ids.empty());
  EXPECT_EQ(failures[2].status.code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(failures[2].status, "velodyne");
  // A missing requested sequence is still an error of the whole request.
  failures.clear();
  EXPECT_EQ(Dataset::OpenSkippingBadSequences(root, std::vector<std::string>{"07"}, &failures)
                .status()
                .code(),
            ErrorCode::kNotFound);
  fs::remove_all(root);
}

TEST(DatasetTest, OpeningErrorsNameThePlace) {
  const fs::path root = MakeTempDir("open_errors");
  auto missing = Dataset::Open(root / "nope");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(missing.status(), (root / "nope").string());
  EXPECT_MESSAGE_HAS(missing.status(), "does not exist");

  auto no_sequences = Dataset::Open(root);
  ASSERT_FALSE(no_sequences.ok());
  EXPECT_MESSAGE_HAS(no_sequences.status(), "no sequences/ folder");

  const fs::path seq_dir = WriteFakeSequence(root, "00", 1);
  WriteFakeSequence(root, "02", 1);
  auto unknown = Dataset::Open(root, std::vector<std::string>{"00", "05"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_MESSAGE_HAS(unknown.status(), "sequence '05' not found");
  EXPECT_MESSAGE_HAS(unknown.status(), "present: 00, 02");
  auto names = ListSequenceNames(root, std::vector<std::string>{"02", "00", "02"});
  ASSERT_TRUE(names.ok());
  EXPECT_EQ(*names, (std::vector<std::string>{"02", "00"}));

  fs::remove(seq_dir / "calib.txt");
  auto no_calib = Dataset::Open(root);
  ASSERT_FALSE(no_calib.ok());
  EXPECT_EQ(no_calib.status().code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(no_calib.status(), (seq_dir / "calib.txt").string());

  WriteText(seq_dir / "calib.txt", ul::testing::FakeCalibText(true, false));
  auto no_tr = Dataset::Open(root);
  ASSERT_FALSE(no_tr.ok());
  EXPECT_MESSAGE_HAS(no_tr.status(), "no Tr");

  WriteText(seq_dir / "calib.txt", ul::testing::FakeCalibText());
  fs::remove(seq_dir / "poses.txt");
  auto no_poses = Dataset::Open(root);
  ASSERT_FALSE(no_poses.ok());
  EXPECT_MESSAGE_HAS(no_poses.status(), (seq_dir / "poses.txt").string());

  fs::remove_all(seq_dir / "velodyne");
  auto no_scans = Sequence::Open(seq_dir);
  ASSERT_FALSE(no_scans.ok());
  EXPECT_MESSAGE_HAS(no_scans.status(), (seq_dir / "velodyne").string());
  fs::remove_all(root);
}

}  // namespace
}  // namespace ul::io

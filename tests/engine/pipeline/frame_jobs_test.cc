// tests/engine/pipeline/frame_jobs_test.cc
// Job listing over a KITTI-layout root: order, frame indices, errors; and on the real mini set.
#include "engine/pipeline/frame_jobs.h"

#include <gtest/gtest.h>

#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::pipeline {
namespace {

namespace fs = std::filesystem;

TEST(FrameJobsTest, ListsSequencesAndFramesInOrder) {
  const fs::path root = testing::MakeTempDir("frame_jobs");
  for (const char* f : {"sequences/07/velodyne/000002.bin", "sequences/07/velodyne/000000.bin",
                        "sequences/03/velodyne/000010.bin", "sequences/03/velodyne/notes.txt",
                        "sequences/11/velodyne/scan_b.bin", "sequences/11/velodyne/scan_a.bin"}) {
    ASSERT_TRUE(io::WriteFileAtomic(root / f, "").ok());
  }
  auto jobs = ListFrameJobs(root, {});
  ASSERT_TRUE(jobs.ok()) << jobs.status().ToString();
  ASSERT_EQ(jobs->size(), 5u);
  EXPECT_EQ((*jobs)[0].sequence, "03");
  EXPECT_EQ((*jobs)[0].frame_index, 10u);
  EXPECT_EQ((*jobs)[1].frame, "000000");
  EXPECT_EQ((*jobs)[2].frame_index, 2u);
  EXPECT_EQ((*jobs)[3].frame, "scan_a");
  EXPECT_EQ((*jobs)[4].frame_index, 1u);  // not numeric: its position
  EXPECT_EQ((*jobs)[2].input_file, (root / "sequences/07/velodyne/000002.bin").string());
  auto only = ListFrameJobs(root, {"07"});
  ASSERT_TRUE(only.ok());
  EXPECT_EQ(only->size(), 2u);
  auto missing = ListFrameJobs(root, {"99"});
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(missing.status().message().find("sequences/99/velodyne"), std::string::npos);
  EXPECT_EQ(ListFrameJobs(root / "nope", {}).status().code(), ErrorCode::kNotFound);
  fs::remove_all(root);
}

TEST(FrameJobsTest, KittiMini) {
  UL_REQUIRE_KITTI_MINI(root);
  auto jobs = ListFrameJobs(root, {"00", "02"});
  ASSERT_TRUE(jobs.ok()) << jobs.status().ToString();
  ASSERT_EQ(jobs->size(), 20u);
  EXPECT_EQ(jobs->back().sequence, "02");
  EXPECT_EQ(jobs->back().frame_index, 9u);
}

}  // namespace
}  // namespace ul::pipeline

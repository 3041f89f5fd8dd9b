// tests/engine/eval/output_status_test.cc
// `info --pred`'s reading of an OUT folder: frames done with the record's run key, frames holding
// another key's outputs or missing a file, the last run's failures, and a run holding OUT.
#include "engine/eval/output_status.h"

#include <gtest/gtest.h>

#include <string>

#include "engine/io/atomic_file.h"
#include "engine/pipeline/batch_runner.h"
#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

namespace fs = std::filesystem;

TEST(OutputStatusTest, CountsDoneOtherAndFailedFramesAndSeesTheWriter) {
  const fs::path dir = testing::MakeTempDir("output_status");
  LabellingRecord record;
  record.model_path = "m.ulm";
  record.model_checksum = 7;
  record.class_map = "paper7";
  record.settings_json = R"({"window":3})";
  std::vector<pipeline::FrameJob> jobs;
  for (const char* frame : {"000000", "000001", "000002", "000003", "000004"}) jobs.push_back({"01", frame, 0, "", false});
  const auto run = [&](const std::string& key, const std::string& fail) {
    pipeline::BatchOptions o;
    o.out_dir = dir;
    o.threads = 1;
    o.progress = pipeline::ProgressMode::kOff;
    o.run_key = key;
    o.run_files.push_back({LabellingRecordPath({}, "01"), LabellingRecordJson(record)});
    return pipeline::RunBatch(
        jobs,
        [&](const pipeline::FrameJob& job) -> Result<pipeline::FrameOutputs> {
          if (job.frame == fail) return Status(ErrorCode::kCorruptData, "bad scan");
          pipeline::FrameOutputs out;
          out.files.push_back({fs::path("sequences/01/labels") / (job.frame + ".label"), key + job.frame});
          return out;
        },
        o);
  };
  // Frames 0-4 made under another key, then 0-3 again under the record's with frame 3 failing:
  // frames 0-2 done, frame 3 failed (its old outputs removed), frame 4 still the other key's.
  ASSERT_TRUE(run("other", "").ok());
  jobs.pop_back();
  ASSERT_TRUE(run(record.RunKey(), "000003").ok());
  auto status = ReadOutputStatus(dir, {}, {});
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  EXPECT_FALSE(status->writer.has_value());
  ASSERT_EQ(status->sequences.size(), 1u);
  const SequenceOutputStatus& s = status->sequences[0];
  EXPECT_EQ(s.sequence, "01");
  ASSERT_TRUE(s.record.has_value());
  EXPECT_EQ(s.record->RunKey(), record.RunKey());
  EXPECT_EQ(s.done, 3u);
  EXPECT_EQ(s.other, 1u);
  EXPECT_EQ(s.failed, 1u);
  EXPECT_FALSE(s.dataset_frames.has_value());
  // A file of frame 1 gone: no longer done.
  fs::remove(dir / "sequences/01/labels/000001.label");
  EXPECT_EQ(ReadOutputStatus(dir, {}, {})->sequences[0].done, 2u);
  {
    auto lock = pipeline::OutDirLock::Acquire(dir);
    ASSERT_TRUE(lock.ok());
    const auto held = ReadOutputStatus(dir, {}, {});
    ASSERT_TRUE(held->writer.has_value());
    EXPECT_EQ(*held->writer, std::to_string(::getpid()));
  }
  EXPECT_FALSE(ReadOutputStatus(dir, {}, {})->writer.has_value());
  EXPECT_EQ(ReadOutputStatus(dir / "nothing", {}, {}).status().code(), ErrorCode::kNotFound);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::eval

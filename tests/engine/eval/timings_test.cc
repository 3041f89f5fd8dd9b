// tests/engine/eval/timings_test.cc
// Timing records: written lines read back, a killed run's partial last line dropped, a resumed
// frame counted once, and the Table 4 summary's means and maxima computed by hand.
#include "engine/eval/timings.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

FrameTimings Frame(const std::string& frame, double seg, double mrf) {
  FrameTimings t;
  t.sequence = "02";
  t.frame = frame;
  t.Add("image_segmentation", seg);
  t.Add("mrf_inference", mrf);
  return t;
}

TEST(TimingsTest, WriteReadSummarise) {
  const auto dir = testing::MakeTempDir("timings");
  const auto path = dir / "timings.jsonl";
  {
    auto writer = TimingsWriter::Open(path);
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer->Append(Frame("000000", 10, 1)).ok());
    ASSERT_TRUE(writer->Append(Frame("000001", 30, 3)).ok());
    ASSERT_TRUE(writer->Append(Frame("000002", 99, 99)).ok());  // redone below
    ASSERT_TRUE(writer->Append(Frame("000002", 20, 2)).ok());
  }
  // A killed run: half a line at the end.
  { std::ofstream(path, std::ios::app) << R"({"sequence":"02","frame":"0000)"; }
  auto frames = ReadTimings(path);
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  ASSERT_EQ(frames->size(), 4u);
  const auto rows = SummariseTimings(*frames);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].stage, "image_segmentation");
  EXPECT_NEAR(rows[0].mean_ms, 20.0, 1e-9);
  EXPECT_NEAR(rows[0].max_ms, 30.0, 1e-9);
  EXPECT_EQ(rows[0].frames, 3u);
  EXPECT_EQ(rows[1].stage, "mrf_inference");
  EXPECT_NEAR(rows[1].mean_ms, 2.0, 1e-9);
  EXPECT_EQ(rows[2].stage, "overall");
  EXPECT_NEAR(rows[2].mean_ms, 22.0, 1e-9);
  EXPECT_NEAR(rows[2].max_ms, 33.0, 1e-9);
  const std::string table = FormatTimingTable(rows);
  EXPECT_NE(table.find("Mean (ms)"), std::string::npos);
  EXPECT_NE(table.find("Overall"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(TimingsTest, AddAccumulatesAndTotalOverrides) {
  FrameTimings t;
  t.Add("a", 1.5);
  t.Add("b", 2.0);
  t.Add("a", 0.5);
  ASSERT_EQ(t.stages.size(), 2u);
  EXPECT_DOUBLE_EQ(t.stages[0].second, 2.0);
  EXPECT_DOUBLE_EQ(t.Total(), 4.0);
  t.total_ms = 10.0;
  EXPECT_DOUBLE_EQ(t.Total(), 10.0);
  { ScopedStageTimer timer(&t, "c"); }
  EXPECT_EQ(t.stages.back().first, "c");
  EXPECT_GE(t.stages.back().second, 0.0);
}

TEST(TimingsTest, CorruptMiddleLineIsAnError) {
  const auto dir = testing::MakeTempDir("timings_bad");
  const auto path = dir / "t.jsonl";
  std::ofstream(path) << FormatTimingsLine(Frame("000000", 1, 1)) << "not json\n"
                      << FormatTimingsLine(Frame("000001", 1, 1));
  auto r = ReadTimings(path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kCorruptData);
  EXPECT_NE(r.status().message().find("line 2"), std::string::npos);
  EXPECT_EQ(ReadTimings(dir / "none.jsonl").status().code(), ErrorCode::kNotFound);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ul::eval

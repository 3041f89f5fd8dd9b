// tests/engine/io/reader_fuzz_test.cc
// A small deterministic fuzz loop over every reader of user files: a few hundred random byte
// flips, overwrites, deletions and truncations (fixed seeds) of a valid file each, checksummed
// files also with the checksum made to match (model files: tests/engine/learn). Every result
// must be a value that keeps the reader's contract or an error whose message names the file; a
// scan that still loads also goes through the front end. No crash, UL_CHECK or exception (the
// test build has assertions on). Kept to a few seconds in all.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>

#include "engine/eval/labelling_record.h"
#include "engine/eval/patch_records.h"
#include "engine/eval/timings.h"
#include "engine/frontend/frontend.h"
#include "engine/io/atomic_file.h"
#include "engine/io/checksum.h"
#include "engine/io/classmap.h"
#include "engine/io/kitti.h"
#include "engine/pipeline/batch_runner.h"
#include "engine/synth/generator.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::Contains;

// One random change of `bytes`: flip bits of 1..4 bytes, overwrite a byte, delete a range, or
// cut the end off. `text`: overwrites use characters a hand-edited text file would hold.
std::string Mutate(const std::string& bytes, std::mt19937* rng, bool text) {
  std::string out = bytes;
  if (out.empty()) return out;
  std::uniform_int_distribution<size_t> pos(0, out.size() - 1);
  static const std::string kTextChars = "0123456789.-+eE nan inf\t\n:PTr";
  switch ((*rng)() % 4) {
    case 0: {
      const int n = 1 + int((*rng)() % 4);
      for (int k = 0; k < n; ++k) out[pos(*rng)] ^= char(1 + (*rng)() % 255);
      break;
    }
    case 1:
      out[pos(*rng)] = text ? kTextChars[(*rng)() % kTextChars.size()] : char((*rng)() % 256);
      break;
    case 2: {
      const size_t at = pos(*rng);
      out.erase(at, 1 + (*rng)() % std::min<size_t>(16, out.size() - at));
      break;
    }
    default:
      out.resize(pos(*rng));
      break;
  }
  return out;
}

// A changed file either reads or fails with a message naming it.
template <typename R>
void ExpectOkOrNamed(const R& r, const fs::path& file, const std::string& mutant) {
  if (r.ok()) return;
  EXPECT_TRUE(Contains(r.status().message(), file.filename().string()))
      << r.status().ToString() << "\nfor input: " << mutant.substr(0, 200);
  EXPECT_NE(r.status().code(), ErrorCode::kInternal) << r.status().ToString();
}

TEST(ReaderFuzzTest, TextFilesReadOrNameTheFile) {
  const fs::path dir = ::ul::testing::MakeTempDir("fuzz_text");
  const std::string calib = ::ul::testing::FakeCalibText() + "P3: 32 0 32 -3 0 32 24 0 0 0 1 0\n";
  const std::string poses = ::ul::testing::FakePosesText(4);
  const std::string times = "0.0\n0.1\n0.2\n0.3\n";
  std::mt19937 rng(11);
  for (int iter = 0; iter < 300; ++iter) {
    const std::string c = Mutate(calib, &rng, iter % 2 == 0);
    ::ul::testing::WriteText(dir / "calib.txt", c);
    const auto cal = LoadCalibration(dir / "calib.txt");
    ExpectOkOrNamed(cal, dir / "calib.txt", c);
    if (cal.ok()) {
      EXPECT_TRUE(cal->P2.allFinite() && cal->T_cam0_lidar.allFinite()) << c;
    }
    const std::string p = Mutate(poses, &rng, iter % 2 == 0);
    ::ul::testing::WriteText(dir / "poses.txt", p);
    const auto pr = LoadPoses(dir / "poses.txt");
    ExpectOkOrNamed(pr, dir / "poses.txt", p);
    if (pr.ok()) {
      for (const auto& m : *pr) EXPECT_TRUE(m.allFinite()) << p;
    }
    const std::string t = Mutate(times, &rng, iter % 2 == 0);
    ::ul::testing::WriteText(dir / "times.txt", t);
    const auto tr = LoadTimes(dir / "times.txt");
    ExpectOkOrNamed(tr, dir / "times.txt", t);
    if (tr.ok()) {
      for (double s : *tr) EXPECT_TRUE(std::isfinite(s)) << t;
    }
  }
  fs::remove_all(dir);
}

TEST(ReaderFuzzTest, ClassMapsParseOrNameTheFile) {
  const auto path = ResolveClassMapPath("semantickitti");
  ASSERT_TRUE(path.ok()) << path.status().ToString();
  const std::string good = ReadFile(*path).value();
  std::mt19937 rng(15);
  for (int iter = 0; iter < 300; ++iter) {
    const std::string text = Mutate(good, &rng, iter % 2 == 0);
    const auto map = ClassMap::FromJson(text, "fuzz.json");
    if (map.ok()) {
      EXPECT_GE(map->num_classes(), 1);
    } else {
      EXPECT_TRUE(Contains(map.status().message(), "fuzz.json")) << map.status().message();
    }
  }
}

TEST(ReaderFuzzTest, ImagesDecodeOrNameTheFile) {
  const fs::path dir = ::ul::testing::MakeTempDir("fuzz_png");
  ::ul::testing::WritePng(dir / "good.png");
  const std::string good = ReadFile(dir / "good.png").value();
  std::mt19937 rng(12);
  for (int iter = 0; iter < 300; ++iter) {
    const std::string bytes = Mutate(good, &rng, false);
    ::ul::testing::WriteText(dir / "f.png", bytes);
    const auto image = LoadImage(dir / "f.png");
    ExpectOkOrNamed(image, dir / "f.png", "");
    if (image.ok()) {
      EXPECT_EQ(image->type(), CV_8UC3);
      EXPECT_FALSE(image->empty());
    }
  }
  fs::remove_all(dir);
}

// Scans (and their labels) of a small synthetic frame: a scan that still loads holds only finite
// points with consistent indices, and the front end runs on it (or fails with a Status).
TEST(ReaderFuzzTest, ScansAndLabelsLoadOrNameTheFileAndTheFrontEndCopes) {
  const fs::path dir = ::ul::testing::MakeTempDir("fuzz_scan");
  synth::SynthOptions opt;
  opt.frames = 1;
  opt.width = 160;
  opt.height = 64;
  opt.beams = 16;
  opt.azimuth_step_deg = 1.0;
  ASSERT_TRUE(synth::WriteSynthDataset(dir / "city", opt).ok());
  const fs::path seq = dir / "city" / "sequences" / "00";
  const fs::path bin = seq / "velodyne" / "000000.bin", label = seq / "labels" / "000000.label";
  const std::string scan = ReadFile(bin).value(), labels = ReadFile(label).value();
  const Calibration calib = LoadCalibration(seq / "calib.txt").value();
  const cv::Mat image = LoadImage(seq / "image_2" / "000000.png").value();
  std::mt19937 rng(13);
  std::uniform_int_distribution<size_t> byte(0, scan.size() - 1);
  int loaded = 0;
  for (int iter = 0; iter < 200; ++iter) {
    // Mostly many damaged points (up to 64 random bytes: garbage floats, NaN, huge values),
    // sometimes a cut or a change of the label file.
    std::string s = scan, l = labels;
    if (iter % 4 == 3) {
      s = Mutate(scan, &rng, false);
      l = Mutate(labels, &rng, false);
    } else {
      const int n = 1 + int(rng() % 64);
      for (int k = 0; k < n; ++k) s[byte(rng)] = char(rng() % 256);
    }
    ::ul::testing::WriteText(bin, s);
    ::ul::testing::WriteText(label, l);
    const auto scene = LoadScene(seq, "000000", 0, calib, Eigen::Matrix4d::Identity(),
                                 SceneParts{.image = false, .labels = true});
    if (!scene.ok()) {
      const std::string m = scene.status().message();
      EXPECT_TRUE(Contains(m, "000000.bin") || Contains(m, "000000.label")) << m;
      continue;
    }
    ++loaded;
    ASSERT_EQ(scene->source_index.size(), scene->points.size());
    ASSERT_EQ(scene->labels.size(), scene->points.size());
    EXPECT_EQ(scene->points.size() + scene->nonfinite_dropped, scene->num_file_points);
    for (const LidarPoint& p : scene->points) {
      ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    }
    Scene with_image = *scene;
    with_image.image = image;
    io::CameraView view;
    const auto fe = frontend::RunFrontend(with_image, frontend::FrontendConfig{}, &view);
    if (fe.ok()) {
      for (float f : fe->features) ASSERT_TRUE(std::isfinite(f));
    } else {
      EXPECT_NE(fe.status().code(), ErrorCode::kInternal) << fe.status().ToString();
    }
  }
  EXPECT_GT(loaded, 100);
  fs::remove_all(dir);
}

TEST(ReaderFuzzTest, EvalAndResumeFilesDecodeOrFail) {
  const fs::path dir = ::ul::testing::MakeTempDir("fuzz_records");
  eval::PatchRecordTable table;
  table.num_classes = 3;
  for (uint32_t p = 0; p < 5; ++p) {
    eval::PatchRecord row;
    row.frame_index = 2;
    row.patch_id = p;
    row.pixel_count = 40 + p;
    row.gt_class = int(p % 3);
    row.gt_purity = 0.75f;
    row.pre_mrf_label = int(p % 3);
    row.posterior = {0.2f, 0.3f, 0.5f};
    row.spatial_label = 1;
    row.spatiotemporal_label = 2;
    const std::vector<uint32_t> points = {p, p + 10, p + 20};
    table.Add(row, points);
  }
  const std::string records = eval::EncodePatchRecords(table).value();
  eval::FrameTimings timings;
  timings.sequence = "00";
  timings.frame = "000001";
  timings.Add("load", 1.5);
  timings.Add("inference", 2.5);
  const std::string timing_lines = eval::FormatTimingsLine(timings) + eval::FormatTimingsLine(timings);
  pipeline::FrameJob job;
  job.sequence = "00";
  job.frame = "000001";
  ::ul::testing::WriteText(dir / "out" / "sequences" / "00" / "labels" / "000001.label", "abcd");
  const std::string marker = "ul_done 1\n4 sequences/00/labels/000001.label\n";
  const std::string key = "model 0123456789abcdef settings fedcba9876543210";
  const std::string keyed_marker = "ul_done 2\nkey " + key + "\n4 sequences/00/labels/000001.label\n";
  eval::LabellingRecord record;
  record.model_path = "m.ulm";
  record.class_map = "paper7";
  record.class_names = {"grass"};
  record.output_ids = {1};
  record.settings_json = R"({"window":3,"overlays":true})";
  const std::string record_json = eval::LabellingRecordJson(record);
  std::mt19937 rng(14);
  for (int iter = 0; iter < 300; ++iter) {
    // Damage the checksum sees, and damage behind a checksum made to match (a file written
    // wrong, or crafted), which only the decoder's own checks can catch.
    std::string body = Mutate(records.substr(0, records.size() - sizeof(uint64_t)), &rng, false);
    const uint64_t hash = io::Fnv1a64(body);
    body.append(reinterpret_cast<const char*>(&hash), sizeof(hash));
    for (const std::string& r : {Mutate(records, &rng, false), body}) {
      const auto decoded = eval::DecodePatchRecords(r, "f.patches");
      if (decoded.ok()) {
        EXPECT_TRUE(eval::ValidatePatchRecords(*decoded).ok());
      } else {
        EXPECT_TRUE(Contains(decoded.status().message(), "f.patches")) << decoded.status().message();
      }
    }
    ::ul::testing::WriteText(dir / "timings.jsonl", Mutate(timing_lines, &rng, true));
    const auto read = eval::ReadTimings(dir / "timings.jsonl");
    if (!read.ok()) {
      EXPECT_TRUE(Contains(read.status().message(), "timings.jsonl")) << read.status().message();
    }
    // A damaged done marker never claims a frame whose file it does not list with its size.
    // (Cut at a line end it is still a valid marker listing fewer files; see batch_runner.h.)
    const std::string m = Mutate(marker, &rng, true);
    ::ul::testing::WriteText(pipeline::DoneMarkerPath(dir / "out", job), m);
    if (pipeline::IsFrameDone(dir / "out", job)) {
      const std::string whole = m.back() == '\n' ? m : m + "\n";
      EXPECT_TRUE(whole == marker || whole == "ul_done 1\n") << m;
    }
    // The same for a keyed marker, and it is done only for its own key.
    const std::string k = Mutate(keyed_marker, &rng, true);
    ::ul::testing::WriteText(pipeline::DoneMarkerPath(dir / "out", job), k);
    if (pipeline::IsFrameDone(dir / "out", job, key)) {
      const std::string whole = k.back() == '\n' ? k : k + "\n";
      EXPECT_TRUE(whole == keyed_marker || whole == "ul_done 2\nkey " + key + "\n") << k;
    }
    // A damaged labelling.json reads back whole or fails naming the file.
    ::ul::testing::WriteText(eval::LabellingRecordPath(dir / "out", "00"), Mutate(record_json, &rng, true));
    const auto read_record = eval::ReadLabellingRecord(dir / "out", "00");
    if (!read_record.ok()) {
      EXPECT_TRUE(Contains(read_record.status().message(), "labelling.json")) << read_record.status().message();
    } else if (read_record->has_value()) {
      EXPECT_EQ((*read_record)->RunKey(), record.RunKey());
    }
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::io

// tests/engine/pipeline/bad_input_test.cc
// The standing rule for bad input, end to end: a small synthetic city (engine/synth, written to a
// temp folder) is labelled after damaging one file per case (scans, labels, images, calib,
// poses, times, the model, the output folder). Each case checks what `urbanlabel label` (and
// train's and eval's readers, where they read that file) must do: a message naming the file and
// the fault; in a batch the bad frame is skipped and listed in failures.json while the others
// are labelled; no partial output file (no temporaries, no outputs of a failed frame). The test
// build has UL_ASSERTIONS=ON, so any UL_CHECK/UL_DCHECK reached from the data aborts the suite.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "engine/eval/evaluate.h"
#include "engine/io/atomic_file.h"
#include "engine/io/dataset.h"
#include "engine/label/labeller.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"
#include "engine/synth/generator.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"
#include "tests/testing/synthetic_model.h"

namespace ul::pipeline {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::Contains;

constexpr size_t kFrames = 3;       // frames of the labelled sequence
constexpr const char* kSeq = "00";  // the sequence every case damages
constexpr const char* kSeqCopy = "01";  // its undamaged copy, where a case damages a whole sequence
constexpr const char* kBad = "000001";

// What a case expects of `label`.
enum class Expect {
  kFrameFails,  ///< frame kBad is skipped and listed, the other frames are labelled
  kSequenceFails,  ///< every frame of the sequence is skipped and listed, naming the file; an
                   ///< undamaged second sequence is labelled
  kAllLabelled  ///< harmless: every frame is labelled
};

struct Case {
  std::string name;
  std::function<void(const fs::path& seq_dir)> damage;
  Expect expect;
  std::vector<std::string> needles;  ///< all in the message (the file's name first)
  /// What train's reader (RunFrontendOnFrames with labels required) must say, all in its
  /// message; empty: it must succeed.
  std::vector<std::string> train_needles;
};

std::vector<io::LidarPoint> ReadScan(const fs::path& bin) {
  const std::string bytes = io::ReadFile(bin).value();
  std::vector<io::LidarPoint> pts(bytes.size() / sizeof(io::LidarPoint));
  std::memcpy(pts.data(), bytes.data(), pts.size() * sizeof(io::LidarPoint));
  return pts;
}

fs::path Scan(const fs::path& seq) { return seq / "velodyne" / (std::string(kBad) + ".bin"); }
fs::path Labels(const fs::path& seq) { return seq / "labels" / (std::string(kBad) + ".label"); }
fs::path Image(const fs::path& seq) { return seq / "image_2" / (std::string(kBad) + ".png"); }

void Truncate(const fs::path& p, uintmax_t size) { fs::resize_file(p, size); }

void ReplaceLine(const fs::path& file, size_t line_no, const std::string& text) {
  std::string all = io::ReadFile(file).value();
  size_t start = 0;
  for (size_t i = 1; i < line_no; ++i) start = all.find('\n', start) + 1;
  const size_t end = all.find('\n', start);
  all = all.substr(0, start) + text + all.substr(end);
  ::ul::testing::WriteText(file, all);
}

void RemoveLine(const fs::path& file, const std::string& prefix) {
  std::string all = io::ReadFile(file).value(), kept;
  size_t start = 0;
  while (start < all.size()) {
    const size_t end = all.find('\n', start);
    const std::string line = all.substr(start, end - start);
    if (line.rfind(prefix, 0) != 0) kept += line + "\n";
    start = end == std::string::npos ? all.size() : end + 1;
  }
  ::ul::testing::WriteText(file, kept);
}

void MapPoints(const fs::path& bin, const std::function<void(size_t, io::LidarPoint*)>& fn) {
  auto pts = ReadScan(bin);
  for (size_t i = 0; i < pts.size(); ++i) fn(i, &pts[i]);
  ::ul::testing::WriteScan(bin, pts);
}

std::vector<Case> Cases() {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  std::vector<Case> c;
  // Scans.
  c.push_back({"scan_truncated", [](const fs::path& s) { Truncate(Scan(s), fs::file_size(Scan(s)) - 7); },
               Expect::kFrameFails, {"000001.bin", "expected a multiple of 16"}, {"000001.bin"}});
  c.push_back({"scan_zero_length", [](const fs::path& s) { Truncate(Scan(s), 0); },
               Expect::kFrameFails, {"000001.bin", "is empty"}, {"000001.bin", "is empty"}});
  c.push_back({"scan_wrong_size", [](const fs::path& s) { Truncate(Scan(s), fs::file_size(Scan(s)) / 32 * 16); },
               Expect::kFrameFails, {"000001.label", "one per point of the scan"},
               {"000001.label", "one per point"}});
  c.push_back({"scan_is_a_folder",
               [](const fs::path& s) {
                 fs::remove(Scan(s));
                 fs::create_directories(Scan(s));
               },
               Expect::kFrameFails, {"000001.bin", "is a folder"}, {"000001.bin", "is a folder"}});
  c.push_back({"scan_some_nan_and_inf",
               [=](const fs::path& s) {
                 MapPoints(Scan(s), [=](size_t i, io::LidarPoint* p) {
                   if (i % 5 == 0) p->x = kNaN;
                   if (i % 7 == 0) p->z = -kInf;
                   if (i % 11 == 0) p->reflectance = kNaN;  // reflectance is not geometry
                 });
               },
               Expect::kAllLabelled, {}, {}});
  c.push_back({"scan_all_nan",
               [=](const fs::path& s) {
                 MapPoints(Scan(s), [=](size_t, io::LidarPoint* p) { p->y = kNaN; });
               },
               Expect::kFrameFails, {"000001.bin", "none is finite"}, {"000001.bin", "none is finite"}});
  c.push_back({"scan_huge_coordinates",
               [](const fs::path& s) {
                 MapPoints(Scan(s), [](size_t i, io::LidarPoint* p) {
                   if (i % 3 == 0) p->x *= 1e30f, p->y *= 1e30f, p->z *= 1e30f;
                   if (i % 3 == 1) p->x = 3e38f;
                 });
               },
               Expect::kAllLabelled, {}, {}});
  c.push_back({"scan_nothing_in_view",
               [](const fs::path& s) {
                 MapPoints(Scan(s), [](size_t, io::LidarPoint* p) { p->x = -std::abs(p->x) - 1.0f; });
               },
               Expect::kAllLabelled, {}, {}});
  c.push_back({"scan_one_point_repeated",
               [](const fs::path& s) {
                 MapPoints(Scan(s), [](size_t, io::LidarPoint* p) { *p = {8.0f, 0.5f, -1.0f, 0.2f}; });
               },
               Expect::kAllLabelled, {}, {}});
  // Ground-truth labels.
  c.push_back({"labels_wrong_length", [](const fs::path& s) { Truncate(Labels(s), fs::file_size(Labels(s)) - 4); },
               Expect::kFrameFails, {"000001.label", "one per point of the scan"},
               {"000001.label", "one per point"}});
  c.push_back({"labels_odd_bytes", [](const fs::path& s) { Truncate(Labels(s), fs::file_size(Labels(s)) - 1); },
               Expect::kFrameFails, {"000001.label", "bytes; expected"}, {"000001.label"}});
  c.push_back({"labels_absent", [](const fs::path& s) { fs::remove(Labels(s)); }, Expect::kAllLabelled,
               {}, {"000001"}});
  // Images.
  c.push_back({"image_truncated", [](const fs::path& s) { Truncate(Image(s), fs::file_size(Image(s)) / 2); },
               Expect::kFrameFails, {"000001.png", "cannot be decoded"}, {"000001.png"}});
  c.push_back({"image_zero_length", [](const fs::path& s) { Truncate(Image(s), 0); },
               Expect::kFrameFails, {"000001.png", "empty"}, {"000001.png", "empty"}});
  c.push_back({"image_corrupt",
               [](const fs::path& s) {
                 std::string png = io::ReadFile(Image(s)).value();
                 png[png.size() / 2] ^= 0x5a;
                 ::ul::testing::WriteText(Image(s), png);
               },
               Expect::kFrameFails, {"000001.png", "cannot be decoded"}, {"000001.png"}});
  c.push_back({"image_not_an_image",
               [](const fs::path& s) { ::ul::testing::WriteText(Image(s), "not a picture\n"); },
               Expect::kFrameFails, {"000001.png", "cannot be decoded"}, {"000001.png"}});
  c.push_back({"image_absent", [](const fs::path& s) { fs::remove(Image(s)); }, Expect::kFrameFails,
               {"000001.png", "does not exist"}, {"000001.png", "does not exist"}});
  c.push_back({"image_too_small",
               [](const fs::path& s) { ::ul::testing::WritePng(Image(s), 10, 8); },
               Expect::kFrameFails, {"000001.png", "is 10x8", "principal point"},
               {"000001.png", "is 10x8"}});
  // Three quarters of the size: the principal point still falls inside it.
  c.push_back({"image_other_size",
               [](const fs::path& s) {
                 const cv::Mat colour = cv::imread(Image(s).string(), cv::IMREAD_COLOR);
                 cv::Mat smaller;
                 cv::resize(colour, smaller, cv::Size(colour.cols * 3 / 4, colour.rows * 3 / 4));
                 ASSERT_TRUE(cv::imwrite(Image(s).string(), smaller));
               },
               Expect::kFrameFails, {"000001.png", "but the sequence's first image", "000000.png"},
               {"000001.png", "but the sequence's first image"}});
  c.push_back({"image_grey",
               [](const fs::path& s) {
                 const cv::Mat colour = cv::imread(Image(s).string(), cv::IMREAD_COLOR);
                 cv::Mat grey;
                 cv::extractChannel(colour, grey, 1);
                 ASSERT_TRUE(cv::imwrite(Image(s).string(), grey));
               },
               Expect::kAllLabelled, {}, {}});
  // Per-sequence text files: the sequence cannot be opened.
  c.push_back({"calib_absent", [](const fs::path& s) { fs::remove(s / "calib.txt"); }, Expect::kSequenceFails,
               {"calib.txt", "does not exist"}, {"calib.txt", "does not exist"}});
  c.push_back({"calib_missing_p2", [](const fs::path& s) { RemoveLine(s / "calib.txt", "P2:"); },
               Expect::kSequenceFails, {"calib.txt", "no P2 line"}, {"calib.txt", "no P2 line"}});
  c.push_back({"calib_missing_tr", [](const fs::path& s) { RemoveLine(s / "calib.txt", "Tr:"); },
               Expect::kSequenceFails, {"calib.txt", "no Tr"}, {"calib.txt", "no Tr"}});
  c.push_back({"calib_malformed_number",
               [](const fs::path& s) { ReplaceLine(s / "calib.txt", 3, "P2: 1 2 3 4 5 6.0.1 7 8 9 10 11 12"); },
               Expect::kSequenceFails, {"calib.txt", "line 3", "'6.0.1' is not a finite number"},
               {"calib.txt", "line 3"}});
  c.push_back({"calib_short_matrix",
               [](const fs::path& s) { ReplaceLine(s / "calib.txt", 3, "P2: 1 2 3 4 5 6 7 8 9 10 11"); },
               Expect::kSequenceFails, {"calib.txt", "P2 has 11 numbers"}, {"calib.txt", "P2 has 11"}});
  c.push_back({"poses_absent", [](const fs::path& s) { fs::remove(s / "poses.txt"); }, Expect::kSequenceFails,
               {"poses.txt", "does not exist"}, {"poses.txt", "does not exist"}});
  c.push_back({"poses_missing_line", [](const fs::path& s) { ::ul::testing::WriteText(s / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n"); },
               Expect::kSequenceFails, {"poses.txt", "has 1 rows", "needs 3"}, {"poses.txt", "needs 3"}});
  c.push_back({"poses_malformed_row",
               [](const fs::path& s) { ReplaceLine(s / "poses.txt", 2, "1 0 0 0 0 1 0 0 0 0 1"); },
               Expect::kSequenceFails, {"poses.txt", "line 2", "11 numbers; expected 12"},
               {"poses.txt", "line 2"}});
  c.push_back({"poses_nan",
               [](const fs::path& s) { ReplaceLine(s / "poses.txt", 2, "1 0 0 nan 0 1 0 0 0 0 1 0"); },
               Expect::kSequenceFails, {"poses.txt", "line 2", "'nan' is not a finite number"},
               {"poses.txt", "line 2"}});
  c.push_back({"poses_not_a_rotation",
               [](const fs::path& s) { ReplaceLine(s / "poses.txt", 2, "0 0 0 1 0 0 0 2 0 0 0 3"); },
               Expect::kSequenceFails, {"poses.txt", "line 2", "not a rotation"}, {"poses.txt", "line 2"}});
  c.push_back({"times_short", [](const fs::path& s) { ::ul::testing::WriteText(s / "times.txt", "0.0\n0.1\n"); },
               Expect::kSequenceFails, {"times.txt", "has 2 rows", "needs 3"}, {"times.txt", "needs 3"}});
  c.push_back({"times_malformed", [](const fs::path& s) { ReplaceLine(s / "times.txt", 2, "0.1s"); },
               Expect::kSequenceFails, {"times.txt", "line 2", "'0.1s' is not a finite number"},
               {"times.txt", "line 2"}});
  c.push_back({"times_absent", [](const fs::path& s) { fs::remove(s / "times.txt"); },
               Expect::kAllLabelled, {}, {}});
  return c;
}

class BadInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(::ul::testing::MakeTempDir("bad_input_city"));
    synth::SynthOptions opt;
    opt.sequences = 1;
    opt.frames = int(kFrames);
    opt.seed = 5;
    opt.width = 320;
    opt.height = 112;
    opt.beams = 24;
    opt.azimuth_step_deg = 0.5;
    auto written = synth::WriteSynthDataset(*root_ / "city", opt);
    ASSERT_TRUE(written.ok()) << written.status().ToString();
    auto dataset = io::Dataset::Open(*root_ / "city");
    ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
    auto model = ::ul::testing::TrainModelBytes(dataset->sequences()[0]);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    model_bytes_ = new std::string(std::move(model).value());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete model_bytes_;
  }

  static std::unique_ptr<label::Labeller> MakeLabeller() {
    auto model = learn::ParseModel(*model_bytes_, "test model");
    EXPECT_TRUE(model.ok()) << model.status().ToString();
    auto labeller = label::Labeller::Create(std::move(model).value(), label::LabelConfig{});
    EXPECT_TRUE(labeller.ok()) << labeller.status().ToString();
    return std::move(labeller).value();
  }

  static Result<label::LabelSummary> Label(const label::Labeller& labeller, const fs::path& data,
                                    const fs::path& out) {
    label::LabelRunOptions run;
    run.batch.out_dir = out;
    run.batch.threads = 2;
    run.batch.progress = ProgressMode::kOff;
    return label::LabelDataset(labeller, data, run);
  }

  // Files under `dir` whose name says they are io::WriteFileAtomic temporaries.
  static std::vector<std::string> Temporaries(const fs::path& dir) {
    std::vector<std::string> found;
    std::error_code ec;
    if (!fs::exists(dir, ec)) return found;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
      if (Contains(e.path().filename().string(), ".tmp.")) found.push_back(e.path().string());
    }
    return found;
  }

  static fs::path* root_;
  static std::string* model_bytes_;
};
fs::path* BadInputTest::root_ = nullptr;
std::string* BadInputTest::model_bytes_ = nullptr;

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + "\n";
  return s;
}

void ExpectHasAll(const std::string& message, const std::vector<std::string>& needles) {
  for (const auto& n : needles) EXPECT_TRUE(Contains(message, n)) << "'" << n << "' not in: " << message;
}

TEST_F(BadInputTest, EveryDamagedFileIsNamedAndTheBatchCarriesOn) {
  const auto labeller = MakeLabeller();
  const fs::path cases_dir = *root_ / "cases";
  for (const Case& c : Cases()) {
    SCOPED_TRACE(c.name);
    const fs::path data = cases_dir / c.name / "data";
    const fs::path out = cases_dir / c.name / "out";
    fs::create_directories(data);
    fs::copy(*root_ / "city", data, fs::copy_options::recursive);
    const fs::path seq = data / "sequences" / kSeq;
    if (c.expect == Expect::kSequenceFails) {  // a second, undamaged sequence to carry on with
      fs::copy(seq, data / "sequences" / kSeqCopy, fs::copy_options::recursive);
    }
    c.damage(seq);

    const auto summary = Label(*labeller, data, out);
    const fs::path labels_dir = out / "sequences" / kSeq / "labels";
    switch (c.expect) {
      case Expect::kSequenceFails: {
        // The sequence cannot be opened: its frames are reported, the run carries on.
        ASSERT_TRUE(summary.ok()) << summary.status().ToString();
        EXPECT_EQ(summary->processed, kFrames);  // all of the undamaged copy, kSeqCopy
        ASSERT_EQ(summary->failed, kFrames);
        for (const FrameFailure& f : summary->failures) {
          EXPECT_EQ(f.sequence, kSeq);
          ExpectHasAll(f.message, c.needles);
          EXPECT_TRUE(Contains(f.file, c.needles[0])) << f.file;
        }
        const auto listed = nlohmann::json::parse(io::ReadFile(FailuresPath(out)).value());
        EXPECT_EQ(listed["failures"].size(), kFrames);
        EXPECT_FALSE(fs::exists(labels_dir));
        for (size_t i = 0; i < kFrames; ++i) {
          const std::string id = ::ul::testing::FrameId(i);
          EXPECT_TRUE(fs::exists(out / "sequences" / kSeqCopy / "labels" / (id + ".label"))) << id;
        }
        break;
      }
      case Expect::kFrameFails: {
        ASSERT_TRUE(summary.ok()) << summary.status().ToString();
        EXPECT_EQ(summary->processed, kFrames - 1);
        ASSERT_EQ(summary->failed, 1u);
        const FrameFailure& f = summary->failures[0];
        EXPECT_EQ(f.frame, kBad);
        ExpectHasAll(f.message, c.needles);
        EXPECT_TRUE(Contains(f.file, c.needles[0])) << f.file;
        const auto listed = nlohmann::json::parse(io::ReadFile(FailuresPath(out)).value());
        ASSERT_EQ(listed["failures"].size(), 1u);
        EXPECT_EQ(listed["failures"][0]["frame"], kBad);
        EXPECT_TRUE(Contains(listed["failures"][0]["file"].get<std::string>(), c.needles[0]));
        for (size_t i = 0; i < kFrames; ++i) {
          const std::string id = ::ul::testing::FrameId(i);
          EXPECT_EQ(fs::exists(labels_dir / (id + ".label")), id != kBad) << id;
          EXPECT_EQ(fs::exists(out / "sequences" / kSeq / "patches" / (id + ".patches")), id != kBad)
              << id;
        }
        break;
      }
      case Expect::kAllLabelled: {
        ASSERT_TRUE(summary.ok()) << summary.status().ToString();
        EXPECT_EQ(summary->failed, 0u) << (summary->failures.empty() ? "" : summary->failures[0].message);
        EXPECT_EQ(summary->processed, kFrames);
        // One label per point of the file, NaN points included (as 0).
        const auto written = io::ReadFile(labels_dir / (std::string(kBad) + ".label"));
        ASSERT_TRUE(written.ok()) << written.status().ToString();
        EXPECT_EQ(written->size() / sizeof(uint32_t), fs::file_size(Scan(seq)) / sizeof(io::LidarPoint));
        break;
      }
    }
    EXPECT_EQ(Joined(Temporaries(out)), "");

    // Train's reader stops at the first bad frame, naming it.
    auto dataset = io::Dataset::Open(data);
    if (!dataset.ok()) {
      ExpectHasAll(dataset.status().message(), c.train_needles);
    } else {
      const auto frames = learn::RunFrontendOnFrames(
          ::ul::testing::AllFrames(dataset->sequences()[0]), frontend::FrontendConfig{}, 2, true);
      if (c.train_needles.empty()) {
        EXPECT_TRUE(frames.ok()) << frames.status().ToString();
      } else {
        ASSERT_FALSE(frames.ok());
        ExpectHasAll(frames.status().message(), c.train_needles);
      }
    }
    fs::remove_all(cases_dir / c.name);
  }
}

// `eval` reads the ground truth under ROOT and label's outputs under OUT: each damaged file
// fails the evaluation with its name and the fault.
TEST_F(BadInputTest, EvalNamesTheDamagedTruthOrPrediction) {
  const fs::path dir = *root_ / "eval";
  const fs::path out = dir / "clean_out";
  ASSERT_TRUE(Label(*MakeLabeller(), *root_ / "city", out).ok());
  const auto classes = io::ClassMap::Load("paper7").value();
  struct EvalCase {
    std::string name;
    std::function<void(const fs::path& truth_seq, const fs::path& pred_seq)> damage;
    std::vector<std::string> needles;
  };
  const std::vector<EvalCase> cases = {
      {"truth_absent", [](const fs::path& t, const fs::path&) { fs::remove(Labels(t)); },
       {"000001.label", "does not exist"}},
      {"truth_wrong_length",
       [](const fs::path& t, const fs::path&) { Truncate(Labels(t), fs::file_size(Labels(t)) - 8); },
       {"000001.label", "points but its ground truth"}},
      {"truth_odd_bytes",
       [](const fs::path& t, const fs::path&) { Truncate(Labels(t), fs::file_size(Labels(t)) - 3); },
       {"000001.label", "multiple of 4"}},
      {"prediction_truncated",
       [](const fs::path&, const fs::path& p) { Truncate(Labels(p), fs::file_size(Labels(p)) - 4); },
       {"000001.label", "points but its ground truth"}},
      {"prediction_unknown_class",
       [](const fs::path&, const fs::path& p) {
         std::string bytes = io::ReadFile(Labels(p)).value();
         bytes[0] = char(0xee), bytes[1] = char(0xee);
         ::ul::testing::WriteText(Labels(p), bytes);
       },
       {"000001.label", "not an output id"}},
      {"patches_bit_flipped",
       [](const fs::path&, const fs::path& p) {
         const fs::path f = p / "patches" / (std::string(kBad) + ".patches");
         std::string bytes = io::ReadFile(f).value();
         bytes[bytes.size() / 2] ^= 0x08;
         ::ul::testing::WriteText(f, bytes);
       },
       {"000001.patches"}},
      {"patches_truncated",
       [](const fs::path&, const fs::path& p) {
         const fs::path f = p / "patches" / (std::string(kBad) + ".patches");
         Truncate(f, fs::file_size(f) / 2);
       },
       {"000001.patches"}},
  };
  for (const EvalCase& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path data = dir / c.name / "data", pred = dir / c.name / "out";
    fs::create_directories(data);
    fs::copy(*root_ / "city", data, fs::copy_options::recursive);
    fs::copy(out, pred, fs::copy_options::recursive);
    c.damage(data / "sequences" / kSeq, pred / "sequences" / kSeq);
    eval::EvaluateOptions options;
    options.pred_dir = pred;
    options.data_root = data;
    const auto e = eval::Evaluate(options, classes);
    ASSERT_FALSE(e.ok());
    ExpectHasAll(e.status().message(), c.needles);
    fs::remove_all(dir / c.name);
  }
  fs::remove_all(dir);
}

// The model `label` loads: truncated, bit-flipped or randomly damaged (a small fuzz loop, fixed
// seed), it fails to load naming the file; it never reaches the labeller half-read.
TEST_F(BadInputTest, DamagedModelFilesFailToLoadNamingTheFile) {
  const fs::path dir = *root_ / "model";
  const fs::path file = dir / "m.ulm";
  const std::string& good = *model_bytes_;
  ::ul::testing::WriteText(file, good.substr(0, good.size() - 100));
  auto r = learn::LoadModel(file);
  ASSERT_FALSE(r.ok());
  ExpectHasAll(r.status().message(), {"m.ulm", "truncated"});
  std::string flipped = good;
  flipped[good.size() * 2 / 3] ^= 0x01;
  ::ul::testing::WriteText(file, flipped);
  r = learn::LoadModel(file);
  ASSERT_FALSE(r.ok());
  ExpectHasAll(r.status().message(), {"m.ulm", "checksum"});
  ::ul::testing::WriteText(file, "");
  r = learn::LoadModel(file);
  ASSERT_FALSE(r.ok());
  ExpectHasAll(r.status().message(), {"m.ulm"});

  std::mt19937 rng(21);
  std::uniform_int_distribution<size_t> pos(0, good.size() - 1);
  for (int iter = 0; iter < 300; ++iter) {
    std::string bytes = good;
    if (iter % 3 == 0) {
      bytes.resize(pos(rng));
    } else {
      const int n = 1 + int(rng() % 4);
      for (int k = 0; k < n; ++k) bytes[pos(rng)] ^= char(1 + rng() % 255);
    }
    const auto m = learn::ParseModel(bytes, "fuzz.ulm");
    ASSERT_FALSE(m.ok()) << "iteration " << iter;  // the checksum covers every byte
    EXPECT_TRUE(Contains(m.status().message(), "fuzz.ulm")) << m.status().message();
  }
  fs::remove_all(dir);
}

// An output folder that cannot be written: the run fails naming the place, and leaves neither
// outputs nor temporaries behind.
TEST_F(BadInputTest, UnwritableOutputFailsNamingThePlace) {
  const fs::path dir = *root_ / "unwritable";
  const auto labeller = MakeLabeller();
  // OUT is a file (the test runs as root, so permissions alone would not stop it).
  ::ul::testing::WriteText(dir / "out_file", "x");
  auto summary = Label(*labeller, *root_ / "city", dir / "out_file");
  ASSERT_FALSE(summary.ok());
  ExpectHasAll(summary.status().message(), {"out_file"});
  // OUT exists but its labels folder is a file: writing the first frame fails and stops the
  // run (continuing would fail every frame), naming the path.
  const fs::path out = dir / "out";
  ::ul::testing::WriteText(out / "sequences" / kSeq / "labels", "in the way");
  summary = Label(*labeller, *root_ / "city", out);
  ASSERT_FALSE(summary.ok());
  ExpectHasAll(summary.status().message(), {"labels"});
  EXPECT_EQ(Joined(Temporaries(out)), "");
  FrameJob first;
  first.sequence = kSeq;
  first.frame = "000000";
  EXPECT_FALSE(IsFrameDone(out, first));
  EXPECT_FALSE(fs::exists(out / "sequences" / kSeq / "patches" / "000000.patches"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::pipeline

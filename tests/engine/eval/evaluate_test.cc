// tests/engine/eval/evaluate_test.cc
// End to end on a fabricated prediction / ground-truth pair (SemanticKITTI ids, 12 points, 3
// patches) whose confusion counts are worked out by hand below: the library, the JSON keys, the
// printed tables, the PNG heat maps and the CLI's errors (through UL_CLI_PATH).
#include "engine/eval/evaluate.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "engine/eval/output_layout.h"
#include "engine/eval/patch_records.h"
#include "engine/eval/report.h"
#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

namespace fs = std::filesystem;

// semantickitti classes: 0 tarmac (40), 1 grass (72), 2 wall (50), 3 foliage (70), 4 vehicle (10).
// point:            0   1   2   3   4   5   6   7   8   9  10  11
// ground truth:    40  40  40  48  50  50  50  70  10  10   0  81   (0 and 81: ignored)
// truth class:      0   0   0   0   2   2   2   3   4   4   -   -
// predicted:       40  40  50  40  50  50  70  70  10   0  40   0   (0: unlabelled)
// patches: A = {0,1,2,3} (tarmac, purity 1), B = {4,5,6,10} (wall, 0.75),
//          C = {7,8,9,11} (vehicle 2 of 4, purity 0.5)
// labels (pre, spatial, spatio-temporal): A (wall, tarmac, tarmac), B (wall, wall, wall),
//          C (foliage, vehicle, none)
std::string Bytes(const std::vector<uint32_t>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * 4);
}

struct Fixture {
  fs::path root, out;
};

Fixture MakeFixture(const std::string& tag) {
  const fs::path dir = testing::MakeTempDir(tag);
  Fixture f{dir / "root", dir / "out"};
  const std::vector<uint32_t> truth = {40, 40, 40, 48, 50, 50, 50, 70, 10, 10, 0, 81};
  // Upper 16 bits (instance ids) must be ignored.
  std::vector<uint32_t> truth_inst = truth;
  truth_inst[4] |= 7u << 16;
  const std::vector<uint32_t> pred = {40, 40, 50, 40, 50, 50, 70, 70, 10, 0, 40, 0};
  for (const char* frame : {"000000", "000001"}) {
    EXPECT_TRUE(
        io::WriteFileAtomic(GroundTruthLabelPath(f.root, "02", frame), Bytes(truth_inst)).ok());
    EXPECT_TRUE(io::WriteFileAtomic(PredictedLabelPath(f.out, "02", frame), Bytes(pred)).ok());
  }
  PatchRecordTable t;
  t.num_classes = 5;
  auto row = [](uint32_t id, int pre, int spatial, int st) {
    PatchRecord p;
    p.patch_id = id;
    p.pre_mrf_label = pre;
    p.spatial_label = spatial;
    p.spatiotemporal_label = st;
    p.posterior = {0.2f, 0.2f, 0.2f, 0.2f, 0.2f};
    return p;
  };
  const std::vector<uint32_t> a = {0, 1, 2, 3}, b = {4, 5, 6, 10}, c = {7, 8, 9, 11};
  t.Add(row(0, 2, 0, 0), a);
  t.Add(row(1, 2, 2, 2), b);
  t.Add(row(2, 3, 4, -1), c);
  EXPECT_TRUE(WritePatchRecords(PatchRecordPath(f.out, "02", "000000"), t).ok());
  return f;
}

io::ClassMap Kitti() {
  auto t = io::ClassMap::Load("semantickitti");
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return *t;
}

TEST(EvaluateTest, HandCountedConfusions) {
  const Fixture f = MakeFixture("eval_counts");
  const io::ClassMap classes = Kitti();
  EvaluateOptions o{f.out, f.root, {}, 0.5, 0};
  auto e = Evaluate(o, classes);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->frames, 2u);
  EXPECT_EQ(e->frames_with_patches, 1u);
  EXPECT_EQ(e->patches, 3u);
  EXPECT_EQ(e->patches_unlabelled[2], 1u);
  // Label files, both frames: (0,0)x3 (2,0) (2,2)x2 (3,2) (3,3) (4,4), twice.
  const auto& lf = e->label_files;
  EXPECT_EQ(lf.at(0, 0), 6u);
  EXPECT_EQ(lf.at(2, 0), 2u);
  EXPECT_EQ(lf.at(2, 2), 4u);
  EXPECT_EQ(lf.at(3, 2), 2u);
  EXPECT_EQ(lf.at(3, 3), 2u);
  EXPECT_EQ(lf.at(4, 4), 2u);
  EXPECT_EQ(lf.Total(), 18u);
  // Per patch pre-MRF: A wall vs tarmac, B wall vs wall, C foliage vs vehicle.
  EXPECT_EQ(e->per_patch[0].at(2, 0), 1u);
  EXPECT_EQ(e->per_patch[0].at(2, 2), 1u);
  EXPECT_EQ(e->per_patch[0].at(3, 4), 1u);
  EXPECT_EQ(e->per_patch[0].Total(), 3u);
  EXPECT_EQ(e->per_patch[1].at(0, 0) + e->per_patch[1].at(2, 2) + e->per_patch[1].at(4, 4), 3u);
  EXPECT_EQ(e->per_patch[2].Total(), 2u);  // C has no spatio-temporal label
  // Per point pre-MRF: A's 4 tarmac points as wall, B's 3 wall points, C's foliage + 2 vehicle.
  EXPECT_EQ(e->per_point[0].at(2, 0), 4u);
  EXPECT_EQ(e->per_point[0].at(2, 2), 3u);
  EXPECT_EQ(e->per_point[0].at(3, 3), 1u);
  EXPECT_EQ(e->per_point[0].at(3, 4), 2u);
  EXPECT_EQ(e->per_point[0].Total(), 10u);
  const StageScores pre = ScoreConfusion(e->per_patch[0]);
  EXPECT_NEAR(*pre.mean_f05, F05(0.5, 1.0) / 3, 1e-12);
  EXPECT_NEAR(*ScoreConfusion(e->per_patch[1]).mean_f05, 1.0, 1e-12);

  // Frame-parallel counting does not depend on the thread count.
  for (int threads : {1, 2}) {
    EvaluateOptions t = o;
    t.max_threads = threads;
    auto again = Evaluate(t, classes);
    ASSERT_TRUE(again.ok());
    for (int s = 0; s < kNumStages; ++s) {
      for (int p = 0; p < 5; ++p) {
        for (int q = 0; q < 5; ++q) {
          EXPECT_EQ(again->per_point[s].at(p, q), e->per_point[s].at(p, q));
          EXPECT_EQ(again->per_patch[s].at(p, q), e->per_patch[s].at(p, q));
        }
      }
    }
    EXPECT_EQ(again->label_files.Total(), e->label_files.Total());
  }

  // A stricter purity drops C per patch but not per point.
  o.min_purity = 0.6;
  auto strict = Evaluate(o, classes);
  ASSERT_TRUE(strict.ok());
  EXPECT_EQ(strict->patches_low_purity, 1u);
  EXPECT_EQ(strict->per_patch[0].Total(), 2u);
  EXPECT_EQ(strict->per_point[0].Total(), 10u);
  fs::remove_all(f.root.parent_path());
}

TEST(EvaluateTest, MinPurityOutsideZeroToOneIsRefused) {
  for (double ok : {0.0, 0.5, 1.0}) EXPECT_TRUE(CheckMinPurity(ok, "eval").ok()) << ok;
  for (double bad : {-0.01, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    const Status s = CheckMinPurity(bad, "tune");
    EXPECT_FALSE(s.ok()) << bad;
    EXPECT_NE(s.message().find("tune: min purity "), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("outside [0, 1]"), std::string::npos) << s.message();
  }
}

TEST(EvaluateTest, BadInputsNameTheFile) {
  const Fixture f = MakeFixture("eval_bad");
  const io::ClassMap classes = Kitti();
  const EvaluateOptions o{f.out, f.root, {}, 0.5, 1};
  // A predicted id the class map does not define.
  ASSERT_TRUE(io::WriteFileAtomic(PredictedLabelPath(f.out, "02", "000001"),
                                  Bytes({40, 40, 40, 40, 99, 0, 0, 0, 0, 0, 0, 0}))
                  .ok());
  auto r = Evaluate(o, classes);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("000001.label' point 4 has label 99"), std::string::npos)
      << r.status().message();
  // A prediction of the wrong length.
  ASSERT_TRUE(io::WriteFileAtomic(PredictedLabelPath(f.out, "02", "000001"), Bytes({40})).ok());
  r = Evaluate(o, classes);
  EXPECT_NE(r.status().message().find("has 1 points but its ground truth"), std::string::npos);
  // Missing ground truth.
  fs::remove(GroundTruthLabelPath(f.root, "02", "000001"));
  r = Evaluate(o, classes);
  EXPECT_EQ(r.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(r.status().message().find("frame 000001"), std::string::npos);
  // A patch member beyond the scan.
  fs::remove(PredictedLabelPath(f.out, "02", "000001"));
  PatchRecordTable t;
  t.num_classes = 5;
  PatchRecord p;
  p.posterior.assign(5, 0.2f);
  const std::vector<uint32_t> far = {500};
  t.Add(p, far);
  ASSERT_TRUE(WritePatchRecords(PatchRecordPath(f.out, "02", "000000"), t).ok());
  r = Evaluate(o, classes);
  EXPECT_NE(r.status().message().find("names point 500"), std::string::npos);
  // Wrong class count for the map.
  t.num_classes = 7;
  t.rows[0].posterior.assign(7, 0.1f);
  ASSERT_TRUE(WritePatchRecords(PatchRecordPath(f.out, "02", "000000"), t).ok());
  r = Evaluate(o, classes);
  EXPECT_NE(r.status().message().find("7 classes"), std::string::npos);
  // No outputs at all.
  EXPECT_EQ(Evaluate({f.root / "nothing", f.root, {}, 0.5, 1}, classes).status().code(),
            ErrorCode::kNotFound);
  fs::remove_all(f.root.parent_path());
}

struct CliResult {
  int exit_code;
  std::string output;
};

CliResult RunCli(const std::string& args) {
  const std::string cmd = std::string(UL_CLI_PATH) + " " + args + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  CliResult r{-1, ""};
  if (pipe == nullptr) return r;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof(buf), pipe)) r.output.append(buf, n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(EvalCliTest, JsonTablesAndPlots) {
  const Fixture f = MakeFixture("eval_cli");
  const fs::path dir = f.root.parent_path();
  // A timings file as the labeller writes it.
  {
    auto writer = TimingsWriter::Open(TimingsPath(f.out));
    ASSERT_TRUE(writer.ok());
    FrameTimings t;
    t.sequence = "02";
    t.frame = "000000";
    t.Add("patch_classification", 12.0);
    ASSERT_TRUE(writer->Append(t).ok());
  }
  const auto r =
      RunCli("eval --pred " + f.out.string() + " --data " + f.root.string() +
             " --sequences 02 --classmap semantickitti --json " + (dir / "report.json").string() +
             " --plots " + (dir / "plots").string() + " --csv " + (dir / "csv").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("Spatio-Temporal Context"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Tarmac/Pavement"), std::string::npos);
  EXPECT_NE(r.output.find("patch_classification"), std::string::npos);
  EXPECT_NE(r.output.find("Mean F0.5"), std::string::npos);

  auto text = io::ReadFile(dir / "report.json");
  ASSERT_TRUE(text.ok());
  const auto j = nlohmann::json::parse(*text);
  for (const char* stage : {"pre_mrf", "spatial", "spatiotemporal"}) {
    SCOPED_TRACE(stage);
    for (const auto* level : {&j, &j["per_patch"], &j["per_point"]}) {
      ASSERT_TRUE(level->contains(stage));
      const auto& s = (*level)[stage];
      ASSERT_TRUE(s.contains("mean_f05"));
      ASSERT_TRUE(s.contains("classes"));
      for (const char* key : {"precision", "recall", "f05", "support"}) {
        EXPECT_TRUE(s["classes"]["tarmac"].contains(key)) << key;
      }
      EXPECT_EQ(s["confusion"]["by_row_precision"].size(), 5u);
      EXPECT_EQ(s["confusion"]["by_column_recall"].size(), 5u);
    }
  }
  EXPECT_NEAR(j["pre_mrf"]["mean_f05"].get<double>(), F05(0.5, 1.0) / 3, 1e-9);
  EXPECT_NEAR(j["spatial"]["mean_f05"].get<double>(), 1.0, 1e-9);
  EXPECT_EQ(j["pre_mrf"]["classes"]["wall"]["support"], 1);
  EXPECT_NEAR(j["pre_mrf"]["classes"]["wall"]["precision"].get<double>(), 0.5, 1e-9);
  // Per point pre-MRF wall: 3 of the 7 points labelled wall are wall.
  EXPECT_NEAR(j["per_point"]["pre_mrf"]["classes"]["wall"]["precision"].get<double>(), 3.0 / 7,
              1e-9);
  // Label files: tarmac P = 6/6, R = 6/8.
  EXPECT_NEAR(j["per_point"]["label_files"]["classes"]["tarmac"]["recall"].get<double>(), 0.75,
              1e-9);
  // Class prior per patch (pre-MRF truth: tarmac, wall, vehicle one each): 1/3 each.
  EXPECT_NEAR(j["class_prior"]["classes"]["vehicle"]["f05"].get<double>(), 1.0 / 3, 1e-9);
  EXPECT_EQ(j["timings"][0]["stage"], "patch_classification");

  int pngs = 0;
  for (const auto& e : fs::directory_iterator(dir / "plots")) {
    const cv::Mat img = cv::imread(e.path().string());
    ASSERT_FALSE(img.empty()) << e.path();
    if (e.path().filename().string().rfind("confusion_", 0) == 0) {
      EXPECT_GT(img.cols, 5 * 84);  // five 84-pixel cells plus the names
      EXPECT_GT(img.rows, 5 * 84);
    }
    ++pngs;
  }
  EXPECT_EQ(pngs, 16);
  EXPECT_TRUE(fs::exists(dir / "plots" / "confusion_per_patch_spatiotemporal_recall.png"));
  EXPECT_TRUE(fs::exists(dir / "plots" / "f05_per_patch.png"));
  auto csv = io::ReadFile(dir / "csv" / "02" / "000000.csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_NE(csv->find("posterior_vehicle"), std::string::npos);
  fs::remove_all(dir);
}

TEST(EvalCliTest, ErrorsAndUsage) {
  const Fixture f = MakeFixture("eval_cli_err");
  auto r =
      RunCli("eval --pred " + f.out.string() + " --data " + f.root.string() + " --classmap paper7");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("urbanlabel: "), std::string::npos);
  EXPECT_NE(r.output.find("not an output id of class map 'paper7'"), std::string::npos) << r.output;
  r = RunCli("eval --pred " + f.out.string() + " --data " + f.root.string() +
             " --classmap /nonexistent/map.json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("/nonexistent/map.json"), std::string::npos);
  r = RunCli("eval --pred " + f.out.string() + " --data " + f.root.string() + " --min-purity 2");
  EXPECT_EQ(r.exit_code, 2);
  r = RunCli("eval --pred " + f.out.string());
  EXPECT_EQ(r.exit_code, 2);
  r = RunCli("eval --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("--plots"), std::string::npos);
  fs::remove_all(f.root.parent_path());
}

}  // namespace
}  // namespace ul::eval

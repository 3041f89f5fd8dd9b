// Tests engine/label/labeller end to end on a small synthetic city, online and batch mode:
// outputs do not depend on the thread count, a resumed run (second half of the frames redone,
// with their window context) gives the same bytes as an uninterrupted one, batch windows are
// centred, and a corrupt frame is reported in failures.json while the others are labelled.
#include "engine/label/labeller.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/synth/generator.h"
#include "tests/testing/shared_data.h"

namespace ul::label {
namespace {
namespace fs = std::filesystem;

class LabellerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() / ("ul_label_city_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    synth::SynthOptions opt;
    opt.sequences = 2;
    opt.frames = 5;
    opt.seed = 3;
    opt.width = 480;
    opt.height = 144;
    opt.beams = 32;
    opt.azimuth_step_deg = 0.35;
    auto written = synth::WriteSynthDataset(*root_, opt);
    ASSERT_TRUE(written.ok()) << written.status().ToString();
    auto dataset = io::Dataset::Open(*root_, std::vector<std::string>{"00"});
    ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
    std::vector<learn::FrameRef> refs;
    for (size_t i = 0; i < dataset->sequences()[0].size(); ++i) refs.push_back({&dataset->sequences()[0], i});
    auto frames = learn::RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, true);
    ASSERT_TRUE(frames.ok()) << frames.status().ToString();
    auto class_map = io::ClassMap::Load("paper7");
    ASSERT_TRUE(class_map.ok());
    learn::LearnConfig config;
    config.vocabulary.tau = 3.0f;
    auto trained = learn::Train(*frames, *class_map, config);
    ASSERT_TRUE(trained.ok()) << trained.status().ToString();
    model_bytes_ = new std::string(learn::SerializeModel(trained->model));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete model_bytes_;
  }

  std::unique_ptr<Labeller> MakeLabeller(WindowMode mode = WindowMode::kOnline,
                                         const fs::path& dump_mrf = {}) {
    auto model = learn::ParseModel(*model_bytes_, "test model");
    EXPECT_TRUE(model.ok()) << model.status().ToString();
    LabelConfig config;
    config.overlays = true;
    config.mode = mode;
    config.dump_mrf_dir = dump_mrf;
    auto labeller = Labeller::Create(std::move(model).value(), config);
    EXPECT_TRUE(labeller.ok()) << labeller.status().ToString();
    return std::move(labeller).value();
  }

  static pipeline::BatchSummary Run(const Labeller& labeller, const fs::path& data,
                                    const fs::path& out, int threads, bool resume) {
    LabelRunOptions run;
    run.sequences = std::vector<std::string>{"01"};
    run.batch.out_dir = out;
    run.batch.threads = threads;
    run.batch.resume = resume;
    run.batch.progress = pipeline::ProgressMode::kOff;
    auto summary = LabelDataset(labeller, data, run);
    EXPECT_TRUE(summary.ok()) << summary.status().ToString();
    return summary.ok() ? *summary : pipeline::BatchSummary{};
  }

  // Every output file (labels, patch records, overlays) by relative path.
  static std::map<std::string, std::string> Outputs(const fs::path& out) {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(out / "sequences")) {
      if (e.is_regular_file()) files[fs::relative(e.path(), out).string()] = *io::ReadFile(e.path());
    }
    return files;
  }

  static fs::path* root_;
  static std::string* model_bytes_;
};
fs::path* LabellerTest::root_ = nullptr;
std::string* LabellerTest::model_bytes_ = nullptr;

class LabellerModeTest : public LabellerTest, public ::testing::WithParamInterface<WindowMode> {};

TEST_P(LabellerModeTest, OutputsIndependentOfThreadsAndResumable) {
  auto labeller = MakeLabeller(GetParam());
  const fs::path dir = testing::MakeTempDir("label");
  const auto one = Run(*labeller, *root_, dir / "one", 1, false);
  EXPECT_EQ(one.processed, 5u);
  EXPECT_EQ(one.failed, 0u);
  const auto two = Run(*labeller, *root_, dir / "two", 2, false);
  const auto a = Outputs(dir / "one"), b = Outputs(dir / "two");
  ASSERT_EQ(a.size(), 15u);  // 5 frames x (.label, .patches, overlay)
  EXPECT_TRUE(a == b) << "outputs differ between 1 and 2 threads";

  // An interrupted run: the last three frames never finished. Resuming redoes them with the
  // frames before them as window context, and ends byte-identical.
  for (const char* frame : {"000002", "000003", "000004"}) {
    fs::remove(pipeline::DoneMarkerPath(dir / "two", {"01", frame, 0, "", false}));
    fs::remove(dir / "two" / "sequences" / "01" / "labels" / (std::string(frame) + ".label"));
  }
  const auto resumed = Run(*labeller, *root_, dir / "two", 2, true);
  EXPECT_EQ(resumed.processed, 3u);
  EXPECT_TRUE(Outputs(dir / "two") == a) << "resumed outputs differ from an uninterrupted run";
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Modes, LabellerModeTest,
                         ::testing::Values(WindowMode::kOnline, WindowMode::kBatch),
                         [](const auto& info) { return std::string(WindowModeName(info.param)); });

// The number of MRF variables of frame `frame`'s window, from its --dump-mrf UAI file.
int WindowVariables(const fs::path& dump, const std::string& frame) {
  std::ifstream in(dump / ("01_" + frame + ".uai"));
  std::string kind;
  int variables = -1;
  in >> kind >> variables;
  EXPECT_EQ(kind, "MARKOV") << frame;
  return variables;
}

TEST_F(LabellerTest, BatchModeCentresTheWindow) {
  const fs::path dir = testing::MakeTempDir("label_batch");
  Run(*MakeLabeller(WindowMode::kOnline, dir / "online_mrf"), *root_, dir / "online", 2, false);
  Run(*MakeLabeller(WindowMode::kBatch, dir / "batch_mrf"), *root_, dir / "batch", 2, false);
  // W = 3. Online, frame i's window is frames i-2..i; batch, i-1..i+1 (clipped at the ends). So
  // the batch window of frame i is the online window of frame i + 1.
  for (const auto& [batch_frame, online_frame] :
       std::vector<std::pair<std::string, std::string>>{
           {"000000", "000001"}, {"000001", "000002"}, {"000002", "000003"}, {"000003", "000004"}}) {
    EXPECT_EQ(WindowVariables(dir / "batch_mrf", batch_frame),
              WindowVariables(dir / "online_mrf", online_frame))
        << "batch " << batch_frame;
  }
  // The last frame has no later frame: its batch window is frames 3..4.
  EXPECT_LT(WindowVariables(dir / "batch_mrf", "000004"),
            WindowVariables(dir / "online_mrf", "000004"));
  fs::remove_all(dir);
}

TEST_F(LabellerTest, CorruptFrameIsReportedAndTheRestLabelled) {
  const fs::path dir = testing::MakeTempDir("label_bad");
  const fs::path data = dir / "data";
  fs::copy(*root_, data, fs::copy_options::recursive);
  const fs::path bad = data / "sequences" / "01" / "velodyne" / "000002.bin";
  fs::resize_file(bad, fs::file_size(bad) - 7);  // no longer a multiple of 16 bytes
  // In batch mode the frames on either side have the gap inside their windows.
  for (WindowMode mode : {WindowMode::kOnline, WindowMode::kBatch}) {
    SCOPED_TRACE(WindowModeName(mode));
    const fs::path out = dir / WindowModeName(mode);
    const auto summary = Run(*MakeLabeller(mode), data, out, 2, false);
    EXPECT_EQ(summary.processed, 4u);
    ASSERT_EQ(summary.failed, 1u);
    EXPECT_NE(summary.failures[0].message.find("000002.bin"), std::string::npos)
        << summary.failures[0].message;
    const auto failures = nlohmann::json::parse(*io::ReadFile(pipeline::FailuresPath(out)));
    EXPECT_NE(failures.dump().find("000002"), std::string::npos) << failures.dump();
    EXPECT_FALSE(fs::exists(out / "sequences" / "01" / "labels" / "000002.label"));
    for (const char* frame : {"000001", "000003", "000004"}) {
      EXPECT_TRUE(fs::exists(out / "sequences" / "01" / "labels" / (std::string(frame) + ".label")))
          << frame;
    }
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::label

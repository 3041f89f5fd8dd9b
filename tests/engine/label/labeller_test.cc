// Tests engine/label/labeller end to end on a small synthetic city, online and batch mode:
// outputs do not depend on the thread count, a resumed run (second half of the frames redone,
// with their window context) gives the same bytes as an uninterrupted one, batch windows are
// centred, a corrupt frame is reported in failures.json while the others are labelled, the
// held-out tuning of the pairwise weights (pairwise_tuning.h) scores what the labeller labels, and
// training and tuning do not depend on the thread count either.
#include "engine/label/labeller.h"
#include "engine/label/pairwise_tuning.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <tbb/task_arena.h>

#include "engine/eval/labelling_record.h"
#include "engine/eval/patch_records.h"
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

  static LabelSummary Run(const Labeller& labeller, const fs::path& data,
                                    const fs::path& out, int threads, bool resume) {
    LabelRunOptions run;
    run.sequences = std::vector<std::string>{"01"};
    run.batch.out_dir = out;
    run.batch.threads = threads;
    run.batch.resume = resume;
    run.batch.progress = pipeline::ProgressMode::kOff;
    auto summary = LabelDataset(labeller, data, run);
    EXPECT_TRUE(summary.ok()) << summary.status().ToString();
    return summary.ok() ? *summary : LabelSummary{};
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

// The front end runs with the settings the model was trained with (its stored config), not
// the defaults: a model whose patches need 60 points gets no smaller patch in label.
TEST_F(LabellerTest, FrontEndUsesTheModelsSettings) {
  auto dataset = io::Dataset::Open(*root_, std::vector<std::string>{"01"});
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  const auto smallest_patch = [&](int min_points) {
    auto model = learn::ParseModel(*model_bytes_, "test model");
    EXPECT_TRUE(model.ok());
    model->config.frontend.patches.min_points = min_points;
    auto labeller = Labeller::Create(std::move(model).value(), LabelConfig{});
    EXPECT_TRUE(labeller.ok()) << labeller.status().ToString();
    auto frame = (*labeller)->ComputeFrame(dataset->sequences()[0], 0);
    EXPECT_TRUE(frame.ok()) << frame.status().ToString();
    size_t smallest = SIZE_MAX;
    for (const auto& p : frame->patch_points) smallest = std::min(smallest, p.size());
    EXPECT_GT(frame->num_patches, 0);
    return smallest;
  };
  EXPECT_LT(smallest_patch(5), 60u);  // the default leaves smaller patches in this frame
  EXPECT_GE(smallest_patch(60), 60u);
}

TEST_P(LabellerModeTest, OutputsIndependentOfThreadsAndResumable) {
  auto labeller = MakeLabeller(GetParam());
  const fs::path dir = testing::MakeTempDir("label");
  const auto one = Run(*labeller, *root_, dir / "one", 1, false);
  EXPECT_EQ(one.processed, 5u);
  EXPECT_EQ(one.failed, 0u);
  const auto two = Run(*labeller, *root_, dir / "two", 2, false);
  const auto a = Outputs(dir / "one"), b = Outputs(dir / "two");
  ASSERT_EQ(a.size(), 16u);  // 5 frames x (.label, .patches, overlay), labelling.json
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

  // The coverage of the labelled frames' points: the frames' own, summed; the same on any thread
  // count; the resumed run counts the three frames it labelled, not its context frames.
  auto dataset = io::Dataset::Open(*root_, std::vector<std::string>{"01"});
  ASSERT_TRUE(dataset.ok()) << dataset.status().ToString();
  learn::VocabularyCoverage frames, last_three;
  for (size_t i = 0; i < 5; ++i) {
    auto frame = labeller->ComputeFrame(dataset->sequences()[0], i);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    frames.Add(frame->coverage);
    if (i >= 2) last_three.Add(frame->coverage);
  }
  EXPECT_GT(frames.points, 0u);
  EXPECT_EQ(one.coverage.points, frames.points);
  EXPECT_EQ(one.coverage.beyond_radius, frames.beyond_radius);
  EXPECT_EQ(two.coverage.points, frames.points);
  EXPECT_EQ(two.coverage.beyond_radius, frames.beyond_radius);
  EXPECT_EQ(resumed.coverage.points, last_three.points);
  EXPECT_EQ(resumed.coverage.beyond_radius, last_three.beyond_radius);
  EXPECT_EQ(one.coverage.tau, labeller->model().config.vocabulary.tau);
  fs::remove_all(dir);
}

// OUT/sequences/<seq>/labelling.json says what made the outputs, and its run key decides what a
// resume skips: resuming with other settings labels every frame again, removes what the first
// run wrote and this one does not (the overlays), and ends as a fresh run with those settings.
TEST_F(LabellerTest, ResumeWithOtherSettingsRelabelsAndTheRecordSaysWhatMadeTheOutputs) {
  const fs::path dir = testing::MakeTempDir("label_record");
  auto first = MakeLabeller();
  Run(*first, *root_, dir / "out", 2, false);
  auto record = eval::ReadLabellingRecord(dir / "out", "01");
  ASSERT_TRUE(record.ok()) << record.status().ToString();
  ASSERT_TRUE(record->has_value());
  const eval::LabellingRecord& r = **record;
  EXPECT_EQ(r.class_map, "paper7");
  EXPECT_EQ(r.class_names.size(), 7u);
  EXPECT_EQ(r.data_root, root_->string());
  uint64_t header_checksum = 0;  // bytes 20-27 of the model file
  std::memcpy(&header_checksum, model_bytes_->data() + 20, 8);
  EXPECT_EQ(r.model_checksum, header_checksum);
  EXPECT_EQ(r.model_checksum, learn::ModelChecksum(first->model()));
  EXPECT_EQ(r.settings_json, first->OutputSettingsJson());
  EXPECT_NE(r.settings_json.find("\"overlays\":true"), std::string::npos);
  EXPECT_EQ(pipeline::ReadDoneMarker(dir / "out", {"01", "000003", 0, "", false})->run_key, r.RunKey());

  auto model = learn::ParseModel(*model_bytes_, "test model");
  ASSERT_TRUE(model.ok());
  LabelConfig other_config;
  other_config.lambda_s = 0.5f;
  auto other = Labeller::Create(std::move(model).value(), other_config);
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  EXPECT_NE((*other)->OutputSettingsJson(), first->OutputSettingsJson());
  const auto resumed = Run(**other, *root_, dir / "out", 2, true);
  EXPECT_EQ(resumed.skipped, 0u);
  EXPECT_EQ(resumed.replaced, 5u);
  EXPECT_EQ(resumed.processed, 5u);
  Run(**other, *root_, dir / "fresh", 1, false);
  const auto out = Outputs(dir / "out");
  EXPECT_EQ(out.size(), 11u);  // 5 x (.label, .patches), labelling.json: no overlay left
  EXPECT_TRUE(out == Outputs(dir / "fresh")) << "the replaced outputs differ from a fresh run's";
  const auto again = Run(**other, *root_, dir / "out", 2, true);
  EXPECT_EQ(again.skipped, 5u);
  EXPECT_EQ(again.replaced, 0u);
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

TEST_F(LabellerTest, ScaledTemporalTermOutputsIndependentOfThreads) {
  // A per-link scale (link_strength) and one from the link's neighbours (pull_cap).
  for (const mrf::TemporalTerm term :
       {mrf::TemporalTerm::kLinkStrength, mrf::TemporalTerm::kPullCap}) {
    SCOPED_TRACE(mrf::TemporalTermName(term));
    auto model = learn::ParseModel(*model_bytes_, "test model").value();
    LabelConfig config;
    config.temporal_term = term;
    config.lambda_t = 1.0f;
    const auto labeller = Labeller::Create(std::move(model), config).value();
    const fs::path dir = testing::MakeTempDir("label_scaled");
    EXPECT_EQ(Run(*labeller, *root_, dir / "one", 1, false).processed, 5u);
    Run(*labeller, *root_, dir / "two", 2, false);
    EXPECT_TRUE(Outputs(dir / "one") == Outputs(dir / "two"));
    fs::remove_all(dir);
  }
}

TEST_F(LabellerTest, TuningScoresTheHeldOutFramesAsTheLabellerLabelsThem) {
  std::shared_ptr<const Labeller> labeller = MakeLabeller();
  auto dataset = io::Dataset::Open(*root_, std::vector<std::string>{"01"}).value();
  const std::vector<size_t> indices = {0, 1, 2, 3, 4};
  std::vector<HeldOutFold> folds;
  folds.push_back(
      PrepareHeldOutFold(labeller, dataset.sequences()[0], indices, 2).value());
  ASSERT_EQ(folds[0].frames.size(), 5u);
  EXPECT_FALSE(folds[0].frames[1].links_to_earlier.at(0).empty());

  TuningGrid grid;
  const LabelConfig own_config;
  grid.lambda_s = {0.0f, own_config.lambda_s};
  grid.lambda_t = {0.0f, own_config.lambda_t};
  grid.terms = {mrf::TemporalTerm::kPotts, mrf::TemporalTerm::kLinkStrength};
  grid.patch_weights = {mrf::PatchWeight::kUniform, mrf::PatchWeight::kSqrtPoints};
  std::vector<std::pair<size_t, size_t>> progress;  // (done, total) per call
  std::vector<double> best_objective;
  const TuningResult r = TunePairwiseWeights(folds, grid, 0.5, 2, [&](size_t done, size_t total,
                                                                      const TuningCandidate& best) {
                           progress.emplace_back(done, total);
                           best_objective.push_back(best.spatiotemporal.objective());
                         }).value();
  // Per patch weight, lambda_t = 0 once per lambda_s (under the first term): 2 x (2 + 2 x 2),
  // less the all-zero weights under the second patch weight (the same argmax labelling).
  ASSERT_EQ(r.candidates.size(), 11u);
  ASSERT_EQ(GridCandidates(grid).size(), 11u);
  for (size_t i = 0; i < r.candidates.size(); ++i) {
    EXPECT_EQ(GridCandidates(grid)[i].lambda_t, r.candidates[i].weights.lambda_t);
  }
  // One progress call per candidate, counting up to the total, the best so far never worse.
  ASSERT_EQ(progress.size(), 11u);
  for (size_t i = 0; i < progress.size(); ++i) EXPECT_EQ(progress[i], std::make_pair(i + 1, size_t{11}));
  EXPECT_TRUE(std::is_sorted(best_objective.begin(), best_objective.end()));
  EXPECT_EQ(best_objective.back(), r.candidates[r.best].spatiotemporal.objective());
  EXPECT_EQ(r.candidates[6].weights.patch_weight, mrf::PatchWeight::kSqrtPoints);
  EXPECT_EQ(r.candidates[5].weights.patch_weight, mrf::PatchWeight::kUniform);
  EXPECT_EQ(r.candidates[6].weights.lambda_t, own_config.lambda_t);  // (0, 0) left out
  // No pairwise weight: the MRF's labels are the argmax, so the scores are pre-MRF's.
  EXPECT_EQ(r.candidates[0].weights.lambda_s, 0.0f);
  EXPECT_EQ(r.candidates[0].weights.lambda_t, 0.0f);
  EXPECT_DOUBLE_EQ(r.candidates[0].spatiotemporal.per_patch, r.pre_mrf.per_patch);
  EXPECT_DOUBLE_EQ(r.candidates[0].spatiotemporal.per_point, r.pre_mrf.per_point);
  for (const auto& c : r.candidates) {
    EXPECT_LE(c.spatiotemporal.objective(), r.candidates[r.best].spatiotemporal.objective());
  }
  EXPECT_GT(r.pre_mrf.per_patch, 0.0);

  // The candidate of a labeller's own weights scores what `label` writes for the frames, for
  // the paper's unaries and the weighted ones.
  for (const mrf::PatchWeight patch_weight : grid.patch_weights) {
    SCOPED_TRACE(mrf::PatchWeightName(patch_weight));
    LabelConfig config;
    config.patch_weight = patch_weight;
    const auto run_labeller =
        Labeller::Create(learn::ParseModel(*model_bytes_, "test model").value(), config).value();
    const auto& own = *std::find_if(r.candidates.begin(), r.candidates.end(), [&](const auto& c) {
      return c.weights.lambda_s == config.lambda_s && c.weights.lambda_t == config.lambda_t &&
             c.weights.temporal_term == config.temporal_term &&
             c.weights.patch_weight == patch_weight;
    });
    const fs::path dir = testing::MakeTempDir("label_tune");
    Run(*run_labeller, *root_, dir, 1, false);
    eval::ConfusionMatrix patch(labeller->class_map().num_classes()),
        point(labeller->class_map().num_classes());
    for (const auto& e : fs::directory_iterator(dir / "sequences" / "01" / "patches")) {
      const auto table =
          eval::DecodePatchRecords(*io::ReadFile(e.path()), e.path().string()).value();
      const size_t frame = table.rows.at(0).frame_index;
      std::vector<int> labels;
      for (const auto& row : table.rows) labels.push_back(row.spatiotemporal_label);
      AddToConfusions(folds[0].frames.at(frame), labels, labeller->class_map(), 0.5, &patch,
                      &point);
    }
    EXPECT_DOUBLE_EQ(eval::ScoreConfusion(patch).mean_f05.value_or(0.0),
                     own.spatiotemporal.per_patch);
    EXPECT_DOUBLE_EQ(eval::ScoreConfusion(point).mean_f05.value_or(0.0),
                     own.spatiotemporal.per_point);
    fs::remove_all(dir);
  }
}

// Training (the front end's frames, the TBB-built quantiser graph; FAISS runs on the calling
// thread whatever the OpenMP setting, engine/learn/faiss_threads.h) and the held-out tuning give the same bytes and scores on one thread as on
// two; both sides are forced, so the test compares a real parallel run on a one-core machine too.
TEST_F(LabellerTest, TrainingAndTuningIndependentOfThreads) {
  auto dataset = io::Dataset::Open(*root_, std::vector<std::string>{"00"}).value();
  std::vector<learn::FrameRef> refs;
  for (size_t i = 0; i < dataset.sequences()[0].size(); ++i) refs.push_back({&dataset.sequences()[0], i});
  const io::ClassMap class_map = io::ClassMap::Load("paper7").value();
  learn::LearnConfig config;
  config.vocabulary.tau = 3.0f;
  const auto train_on = [&](int threads) {
    std::string bytes;
    tbb::task_arena(threads).execute([&] {
      auto frames = learn::RunFrontendOnFrames(refs, frontend::FrontendConfig{}, threads, true);
      ASSERT_TRUE(frames.ok()) << frames.status().ToString();
      auto trained = learn::Train(*frames, class_map, config);
      ASSERT_TRUE(trained.ok()) << trained.status().ToString();
      bytes = learn::SerializeModel(trained->model);
    });
    return bytes;
  };
  const std::string one = train_on(1);
  ASSERT_FALSE(one.empty());
  EXPECT_TRUE(one == train_on(2)) << "the model differs between 1 and 2 threads";
  EXPECT_TRUE(one == *model_bytes_) << "the model differs from the default thread count's";

  std::shared_ptr<const Labeller> labeller = MakeLabeller();
  auto held_out = io::Dataset::Open(*root_, std::vector<std::string>{"01"}).value();
  const std::vector<size_t> indices = {0, 1, 2, 3, 4};
  std::vector<HeldOutFold> folds;
  folds.push_back(PrepareHeldOutFold(labeller, held_out.sequences()[0], indices, 2).value());
  TuningGrid grid;
  grid.lambda_s = {0.0f, 0.02f, 0.05f};
  grid.lambda_t = {0.0f, 0.5f, 1.0f};
  grid.terms = {mrf::TemporalTerm::kPotts, mrf::TemporalTerm::kAgreement};
  grid.patch_weights = {mrf::PatchWeight::kUniform, mrf::PatchWeight::kLogPoints};
  const TuningResult serial = TunePairwiseWeights(folds, grid, 0.5, 1).value();
  const TuningResult parallel = TunePairwiseWeights(folds, grid, 0.5, 2).value();
  ASSERT_EQ(serial.candidates.size(), parallel.candidates.size());
  EXPECT_EQ(serial.best, parallel.best);
  for (size_t c = 0; c < serial.candidates.size(); ++c) {
    SCOPED_TRACE(c);
    EXPECT_EQ(serial.candidates[c].spatiotemporal.per_patch, parallel.candidates[c].spatiotemporal.per_patch);
    EXPECT_EQ(serial.candidates[c].spatiotemporal.per_point, parallel.candidates[c].spatiotemporal.per_point);
  }
}

TEST(PairwiseWeightsFile, RoundTripMissingAndCorrupt) {
  const fs::path dir = testing::MakeTempDir("pairwise_weights");
  EXPECT_EQ(PairwiseWeightsPath("/a/m.ulm"), fs::path("/a/m.ulm.mrf.json"));
  EXPECT_FALSE(LoadPairwiseWeights(dir / "none.json").value().has_value());
  const PairwiseWeights w{0.03f, 1.0f, mrf::TemporalTerm::kLinkOverlap,
                          mrf::PatchWeight::kSqrtPoints};
  ASSERT_TRUE(SavePairwiseWeights(w, R"({"held_out": ["00/000000..000004"]})", dir / "w.json").ok());
  const PairwiseWeights back = LoadPairwiseWeights(dir / "w.json").value().value();
  EXPECT_EQ(back.lambda_s, 0.03f);
  EXPECT_EQ(back.lambda_t, 1.0f);
  EXPECT_EQ(back.temporal_term, mrf::TemporalTerm::kLinkOverlap);
  EXPECT_EQ(back.patch_weight, mrf::PatchWeight::kSqrtPoints);
  // A file of an earlier session (no temporal term, no patch weight) reads as the paper's model.
  ASSERT_TRUE(io::WriteFileAtomic(dir / "old.json", R"({"lambda_s": 0.02, "lambda_t": 0.3})").ok());
  const PairwiseWeights old = LoadPairwiseWeights(dir / "old.json").value().value();
  EXPECT_EQ(old.temporal_term, mrf::TemporalTerm::kPotts);
  EXPECT_EQ(old.patch_weight, mrf::PatchWeight::kUniform);
  EXPECT_NE(io::ReadFile(dir / "w.json")->find("\"lambda_s\": 0.03,"), std::string::npos)
      << *io::ReadFile(dir / "w.json");
  for (const char* bad : {"[1, 2]", R"({"lambda_s": 0.1})", R"({"lambda_s": -1, "lambda_t": 1})",
                          R"({"lambda_s": 0.1, "lambda_t": 1, "temporal_term": "uniform"})",
                          R"({"lambda_s": 0.1, "lambda_t": 1, "patch_weight": "potts"})",
                          R"({"lambda_s": 0.1, "lambda_t": 1, "patch_weight": 2})",
                          // Found by tests/fuzz: past a double's range (nlohmann throws even
                          // from its non-throwing parse), and past a float's.
                          R"({"lambda_s": 5e4555, "lambda_t": 1})", R"({"lambda_s": 1e300, "lambda_t": 1})",
                          "not json"}) {
    ASSERT_TRUE(io::WriteFileAtomic(dir / "bad.json", bad).ok());
    const auto r = LoadPairwiseWeights(dir / "bad.json");
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.status().code(), ErrorCode::kCorruptData);
    EXPECT_NE(r.status().message().find("bad.json"), std::string::npos);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::label

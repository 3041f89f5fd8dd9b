// tests/engine/learn/feature_spill_test.cc
// Training frames' features spilled to the mapped scratch file: spilled frames read the same
// floats as in-memory ones (all spilled, or only those beyond a budget); Train and ExtendModel on
// spilled frames give models byte-identical to in-memory frames; the front end's spilled KITTI
// frames equal its in-memory ones; the mapping outlives the spill and moves with its frames;
// the scratch file leaves no name behind; and an unusable scratch directory or a failing write
// gives a clear kIoError, not a crash.
#include "engine/learn/feature_spill.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <fstream>

#include "engine/learn/scene_frames.h"
#include "engine/learn/synthetic_data.h"
#include "tests/testing/shared_data.h"

namespace ul::learn {
namespace {

FeatureSpillPolicy Budget(uint64_t bytes) {
  FeatureSpillPolicy p;
  p.budget_bytes = bytes;
  return p;
}

// `frames` offered in order under `policy`, then mapped.
Status SpillAll(std::vector<TrainingFrame>& frames, const FeatureSpillPolicy& policy) {
  FeatureSpill spill(policy);
  for (TrainingFrame& f : frames) UL_RETURN_IF_ERROR(spill.Offer(&f));
  return spill.Finish();
}

void ExpectSameFeatures(const std::vector<TrainingFrame>& want, const std::vector<TrainingFrame>& got) {
  ASSERT_EQ(want.size(), got.size());
  for (size_t i = 0; i < want.size(); ++i) {
    const auto a = want[i].feature_values(), b = got[i].feature_values();
    ASSERT_EQ(a.size(), b.size()) << "frame " << i;
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "frame " << i;
  }
}

LearnConfig SyntheticConfig() {
  LearnConfig c;
  c.vocabulary.tau = 1.5f;  // standardised units: about one word per synthetic cluster
  return c;
}

TEST(FeatureSpillTest, SpilledFramesReadTheSameFloats) {
  const auto frames = SyntheticTrainingFrames(5, 20, 3, 4, 30, 0.1f, 5);
  auto spilled = frames;
  FeatureSpillPolicy policy = Budget(0);
  policy.directory = ul::testing::MakeTempDir("feature_spill");
  ASSERT_TRUE(SpillAll(spilled, policy).ok());
  // The scratch file never has a name: nothing in the directory, even while it is mapped.
  EXPECT_TRUE(std::filesystem::is_empty(policy.directory));
  std::filesystem::remove_all(policy.directory);
  for (const TrainingFrame& f : spilled) {
    EXPECT_TRUE(f.features.empty());  // the heap copy is freed
    EXPECT_NE(f.mapping, nullptr);
  }
  ExpectSameFeatures(frames, spilled);
  // The mapping lives with the frames: it outlives the FeatureSpill and follows moved frames.
  std::vector<TrainingFrame> moved = std::move(spilled);
  ExpectSameFeatures(frames, moved);
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_TRUE(ValidateTrainingFrame(moved[i], i).ok());
}

TEST(FeatureSpillTest, OnlyFramesBeyondTheBudgetSpill) {
  const auto frames = SyntheticTrainingFrames(5, 20, 3, 4, 30, 0.1f, 6);
  const uint64_t frame_bytes = frames[0].features.size() * sizeof(float);
  auto mixed = frames;
  FeatureSpill spill(Budget(2 * frame_bytes + frame_bytes / 2));
  for (TrainingFrame& f : mixed) ASSERT_TRUE(spill.Offer(&f).ok());
  ASSERT_TRUE(spill.Finish().ok());
  for (size_t i = 0; i < mixed.size(); ++i) EXPECT_EQ(mixed[i].mapping != nullptr, i >= 2) << "frame " << i;
  EXPECT_EQ(spill.spilled_bytes(), 3 * frame_bytes);
  ExpectSameFeatures(frames, mixed);

  auto never = frames;
  FeatureSpill no_spill(*FeatureSpillPolicy::FromMode("never"));
  for (TrainingFrame& f : never) ASSERT_TRUE(no_spill.Offer(&f).ok());
  ASSERT_TRUE(no_spill.Finish().ok());
  EXPECT_EQ(no_spill.spilled_bytes(), 0u);
  for (const TrainingFrame& f : never) EXPECT_EQ(f.mapping, nullptr);
}

TEST(FeatureSpillTest, ModesParse) {
  EXPECT_EQ(FeatureSpillPolicy::FromMode("auto")->budget_bytes, kFeatureSpillBudgetBytes);
  EXPECT_EQ(FeatureSpillPolicy::FromMode("always")->budget_bytes, 0u);
  EXPECT_EQ(FeatureSpillPolicy::FromMode("never")->budget_bytes, FeatureSpillPolicy::kNeverSpill);
  const auto bad = FeatureSpillPolicy::FromMode("sometimes");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("auto, always or never"), std::string::npos);
}

TEST(FeatureSpillTest, TrainAndExtendOnSpilledFramesGiveIdenticalModels) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(6, 40, K, 6, 40, 0.1f, 17);
  const io::ClassMap map = SyntheticClassMap(K);
  std::vector<TrainingFrame> spilled = frames;
  // Half the frames spilled, so Train reads across both storages.
  ASSERT_TRUE(SpillAll(spilled, Budget(3 * frames[0].features.size() * sizeof(float))).ok());
  ASSERT_EQ(spilled[2].mapping, nullptr);
  ASSERT_NE(spilled[3].mapping, nullptr);
  auto want = Train(std::span(frames).first(4), map, SyntheticConfig());
  auto got = Train(std::span(spilled).first(4), map, SyntheticConfig());
  ASSERT_TRUE(want.ok()) << want.status().message();
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_EQ(SerializeModel(want->model), SerializeModel(got->model));

  auto want_ext = ExtendModel(want->model, std::span(frames).subspan(4), map);
  auto got_ext = ExtendModel(got->model, std::span(spilled).subspan(4), map);
  ASSERT_TRUE(want_ext.ok()) << want_ext.status().message();
  ASSERT_TRUE(got_ext.ok()) << got_ext.status().message();
  EXPECT_EQ(SerializeModel(want_ext->model), SerializeModel(got_ext->model));
}

TEST(FeatureSpillTest, FrontendSpilledKittiFramesEqualInMemoryOnes) {
  UL_REQUIRE_KITTI_MINI(root);
  auto dataset = io::Dataset::Open(root, std::vector<std::string>{"00"});
  ASSERT_TRUE(dataset.ok()) << dataset.status().message();
  const io::Sequence& seq = dataset->sequences()[0];
  const std::vector<FrameRef> refs = {{&seq, 0}, {&seq, 1}, {&seq, 2}};
  auto in_memory = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, true, {},
                                       *FeatureSpillPolicy::FromMode("never"));
  std::vector<std::string> progress;
  auto spilled = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, true,
                                     [&](std::string_view m) { progress.emplace_back(m); }, Budget(0));
  ASSERT_TRUE(in_memory.ok()) << in_memory.status().message();
  ASSERT_TRUE(spilled.ok()) << spilled.status().message();
  for (const TrainingFrame& f : *in_memory) EXPECT_EQ(f.mapping, nullptr);
  for (const TrainingFrame& f : *spilled) EXPECT_NE(f.mapping, nullptr);
  ExpectSameFeatures(*in_memory, *spilled);
  EXPECT_NE(progress.back().find("MiB of features in a mapped scratch file"), std::string::npos);
}

TEST(FeatureSpillTest, UnusableScratchDirectoryIsAClearError) {
  const std::filesystem::path dir = ul::testing::MakeTempDir("feature_spill");
  const std::filesystem::path missing = dir / "no such directory";
  const std::filesystem::path not_dir = dir / "a file";
  std::ofstream(not_dir) << "x";
  for (const auto& scratch : {missing, not_dir}) {
    auto frames = SyntheticTrainingFrames(2, 5, 2, 2, 10, 0.0f, 3);
    FeatureSpillPolicy policy = Budget(0);
    policy.directory = scratch;
    FeatureSpill spill(policy);
    for (TrainingFrame& f : frames) {
      const Status s = spill.Offer(&f);
      ASSERT_FALSE(s.ok());
      EXPECT_EQ(s.code(), ErrorCode::kIoError);
      EXPECT_NE(s.message().find(scratch.string()), std::string::npos) << s.message();
      EXPECT_NE(s.message().find("cannot create"), std::string::npos) << s.message();
      EXPECT_FALSE(f.features.empty());  // a frame that could not spill keeps its features
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(FeatureSpillTest, FailedWriteIsAClearError) {
  // A file-size limit makes the write fail (EFBIG; SIGXFSZ ignored) as a full disk would.
  auto frames = SyntheticTrainingFrames(2, 20, 2, 2, 30, 0.0f, 4);
  rlimit old_limit{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = old_limit;
  small.rlim_cur = 4096;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  FeatureSpill spill(Budget(0));
  const Status s = spill.Offer(&frames[0]);
  setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kIoError);
  EXPECT_NE(s.message().find("writing"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("TMPDIR"), std::string::npos) << s.message();
  EXPECT_FALSE(frames[0].features.empty());
}

}  // namespace
}  // namespace ul::learn

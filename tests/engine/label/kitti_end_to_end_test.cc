// The issue-8 acceptance check on real KITTI frames: a model trained on sequence 00 labels
// sequence 02, and the spatio-temporal stage's mean F0.5 over the classes present beats the
// pre-MRF stage's, per patch and per point, as the paper found (Table 3). Default settings.
#include <gtest/gtest.h>

#include <filesystem>

#include "engine/eval/evaluate.h"
#include "engine/eval/metrics.h"
#include "engine/label/labeller.h"
#include "engine/learn/scene_frames.h"
#include "tests/testing/shared_data.h"

namespace ul::label {
namespace {
namespace fs = std::filesystem;

TEST(KittiEndToEndTest, SpatioTemporalBeatsPreMrfOnSequence02) {
  UL_REQUIRE_KITTI_MINI(root);
  auto train_set = io::Dataset::Open(root, std::vector<std::string>{"00"});
  ASSERT_TRUE(train_set.ok()) << train_set.status().ToString();
  std::vector<learn::FrameRef> refs;
  for (size_t i = 0; i < train_set->sequences()[0].size(); ++i)
    refs.push_back({&train_set->sequences()[0], i});
  auto frames = learn::RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, true);
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  auto class_map = io::ClassMap::Load("semantickitti");
  ASSERT_TRUE(class_map.ok());
  auto trained = learn::Train(*frames, *class_map, learn::LearnConfig{});
  ASSERT_TRUE(trained.ok()) << trained.status().ToString();

  auto labeller = Labeller::Create(std::move(trained->model), LabelConfig{});
  ASSERT_TRUE(labeller.ok()) << labeller.status().ToString();
  const fs::path out = testing::MakeTempDir("kitti_e2e");
  LabelRunOptions run;
  run.sequences = std::vector<std::string>{"02"};
  run.batch.out_dir = out;
  run.batch.progress = pipeline::ProgressMode::kOff;
  auto summary = LabelDataset(**labeller, root, run);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  ASSERT_EQ(summary->processed, 10u);
  ASSERT_EQ(summary->failed, 0u);

  eval::EvaluateOptions options;
  options.pred_dir = out;
  options.data_root = root;
  options.sequences = {"02"};
  auto evaluation = eval::Evaluate(options, *class_map);
  ASSERT_TRUE(evaluation.ok()) << evaluation.status().ToString();
  const auto stage = [&](bool per_point, eval::Stage s) {
    const auto& m = per_point ? evaluation->per_point : evaluation->per_patch;
    return eval::ScoreConfusion(m[static_cast<int>(s)]).mean_f05.value_or(0.0);
  };
  for (bool per_point : {false, true}) {
    const double pre = stage(per_point, eval::Stage::kPreMrf);
    const double spatial = stage(per_point, eval::Stage::kSpatial);
    const double st = stage(per_point, eval::Stage::kSpatioTemporal);
    std::printf("%s mean F0.5: pre-MRF %.3f, spatial %.3f, spatio-temporal %.3f\n",
                per_point ? "per point" : "per patch", pre, spatial, st);
    EXPECT_GT(st, pre) << (per_point ? "per point" : "per patch");
    EXPECT_GT(pre, 0.3) << "the patch classifier itself should be far above chance";
  }
  fs::remove_all(out);
}

}  // namespace
}  // namespace ul::label

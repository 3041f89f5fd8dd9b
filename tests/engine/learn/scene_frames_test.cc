// tests/engine/learn/scene_frames_test.cc
// The front end -> learner bridge on real KITTI frames: every feature row sits in a patch, each
// patch's raw labels are its points' labels (counts match), edges name real patches; the parallel
// pass equals the one-thread pass; and a model trained on one frame classifies another through
// the same arrays with posteriors that sum to 1.
#include "engine/learn/scene_frames.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tests/testing/shared_data.h"

namespace ul::learn {
namespace {

TEST(SceneFramesTest, KittiFramesTrainAndClassify) {
  UL_REQUIRE_KITTI_MINI(root);
  auto dataset = io::Dataset::Open(root, std::vector<std::string>{"00"});
  ASSERT_TRUE(dataset.ok()) << dataset.status().message();
  const io::Sequence& seq = dataset->sequences()[0];
  std::vector<FrameRef> refs = {{&seq, 0}, {&seq, 1}};
  auto frames = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, true);
  ASSERT_TRUE(frames.ok()) << frames.status().message();
  auto serial = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 1, true);
  ASSERT_TRUE(serial.ok());
  for (size_t f = 0; f < 2; ++f) {
    const TrainingFrame& t = (*frames)[f];
    EXPECT_TRUE(std::ranges::equal(t.feature_values(), (*serial)[f].feature_values()));
    EXPECT_EQ(t.point_patch, (*serial)[f].point_patch);
    EXPECT_TRUE(ValidateTrainingFrame(t, f).ok());
    std::vector<size_t> points(t.num_patches(), 0);
    for (uint32_t p : t.point_patch) {
      ASSERT_LT(p, t.num_patches());
      ++points[p];
    }
    for (size_t p = 0; p < t.num_patches(); ++p) EXPECT_EQ(t.patch_raw_labels[p].size(), points[p]) << "patch " << p;
    EXPECT_GT(t.patch_edges.size(), t.num_patches() / 2);
  }
  auto map = io::ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok());
  LearnConfig config;
  config.vocabulary.tau = 4.0f;
  auto trained = Train(std::span(*frames).first(1), *map, config);
  ASSERT_TRUE(trained.ok()) << trained.status().message();
  EXPECT_GT(trained->summary.spatial_edges, 0u);
  auto classifier = MakeClassifier(trained->model);
  ASSERT_TRUE(classifier.ok());
  // The held-out frame's first 40 patches (the scalar reference is slow; the rest drop out).
  const TrainingFrame& held_out = (*frames)[1];
  std::vector<uint32_t> point_patch = held_out.point_patch;
  for (uint32_t& p : point_patch) p = p < 40 ? p : kNoPatch;
  auto out = ClassifyFrame(trained->model, *classifier, held_out.feature_values(), point_patch, 40);
  ASSERT_TRUE(out.ok());
  for (size_t p = 0; p < 40; ++p) {
    if (out->observations.row(p).empty()) continue;
    double total = 0.0;
    for (double v : out->posteriors[p]) total += v;
    EXPECT_NEAR(total, 1.0, 1e-9);
  }
}

}  // namespace
}  // namespace ul::learn

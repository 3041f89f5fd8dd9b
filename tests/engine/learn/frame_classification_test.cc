// tests/engine/learn/frame_classification_test.cc
// ClassifyFramePosteriors (the labeller's fused path) against ClassifyFrame (the reference path:
// standardised copy, Observations, one Posterior per patch): the same words and the same
// classifier code, so the posteriors must be bit-identical, for the seeded quantiser (rows
// standardised as they are read) and a FAISS kind (standardised copy), on synthetic frames with
// points outside every patch and patches without points, and on real KITTI frames.
#include "engine/learn/frame_classification.h"

#include <gtest/gtest.h>

#include "engine/learn/scene_frames.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/training.h"
#include "tests/testing/shared_data.h"

namespace ul::learn {
namespace {

void ExpectSameAsReference(const TrainedModel& model, const TrainingFrame& frame, size_t num_patches,
                           const std::vector<uint32_t>& point_patch, FrameClassificationScratch* scratch) {
  auto classifier = MakeClassifier(model);
  ASSERT_TRUE(classifier.ok()) << classifier.status().message();
  auto want = ClassifyFrame(model, *classifier, frame.features, point_patch, num_patches);
  ASSERT_TRUE(want.ok()) << want.status().message();
  std::vector<double> got;
  ASSERT_TRUE(ClassifyFramePosteriors(model, *classifier, frame.features, point_patch, num_patches, &got, scratch).ok());
  const size_t K = classifier->num_classes();
  ASSERT_EQ(got.size(), num_patches * K);
  for (size_t p = 0; p < num_patches; ++p) {
    for (size_t k = 0; k < K; ++k) ASSERT_EQ(got[p * K + k], want->posteriors[p][k]) << "patch " << p << " class " << k;
  }
}

TEST(FrameClassificationTest, SyntheticEqualsReferenceForSeededAndFlat) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(4, 30, K, 5, 30, 0.1f, 23);
  for (QuantiserKind kind : {QuantiserKind::kSeeded, QuantiserKind::kFlat}) {
    SCOPED_TRACE(QuantiserKindName(kind));
    LearnConfig config;
    config.vocabulary.tau = 1.5f;
    config.quantiser.kind = kind;
    auto trained = Train(std::span(frames).first(3), SyntheticClassMap(K), config);
    ASSERT_TRUE(trained.ok()) << trained.status().message();
    FrameClassificationScratch scratch;  // reused across frames, as the labeller does
    for (const TrainingFrame& f : frames) {
      // Every 7th point in no patch, and two patches more than the points name (empty).
      std::vector<uint32_t> point_patch = f.point_patch;
      for (size_t i = 0; i < point_patch.size(); i += 7) point_patch[i] = kNoPatch;
      ExpectSameAsReference(trained->model, f, f.num_patches() + 2, point_patch, &scratch);
    }
  }
}

TEST(FrameClassificationTest, RejectsMismatchedSizes) {
  const auto frames = SyntheticTrainingFrames(2, 10, 2, 3, 20, 0.0f, 5);
  LearnConfig config;
  config.vocabulary.tau = 1.5f;
  auto trained = Train(frames, SyntheticClassMap(2), config);
  ASSERT_TRUE(trained.ok());
  auto classifier = MakeClassifier(trained->model);
  ASSERT_TRUE(classifier.ok());
  std::vector<double> post;
  FrameClassificationScratch scratch;
  std::vector<float> features = frames[0].features;
  features.pop_back();
  const Status s = ClassifyFramePosteriors(trained->model, *classifier, features, frames[0].point_patch,
                                           frames[0].num_patches(), &post, &scratch);
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.message().find("feature values"), std::string::npos) << s.message();
}

TEST(FrameClassificationTest, KittiEqualsReference) {
  UL_REQUIRE_KITTI_MINI(root);
  auto dataset = io::Dataset::Open(root, std::vector<std::string>{"00", "02"});
  ASSERT_TRUE(dataset.ok()) << dataset.status().message();
  std::vector<FrameRef> refs = {{&dataset->sequences()[0], 0}, {&dataset->sequences()[0], 1},
                                {&dataset->sequences()[1], 0}};
  auto frames = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, false);
  ASSERT_TRUE(frames.ok()) << frames.status().message();
  auto map = io::ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok());
  auto trained = Train(std::span(*frames).first(1), *map, LearnConfig{});
  ASSERT_TRUE(trained.ok()) << trained.status().message();
  FrameClassificationScratch scratch;
  for (size_t f = 1; f < frames->size(); ++f) {
    const TrainingFrame& t = (*frames)[f];
    ExpectSameAsReference(trained->model, t, t.num_patches(), t.point_patch, &scratch);
  }
}

}  // namespace
}  // namespace ul::learn

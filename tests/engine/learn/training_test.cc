// tests/engine/learn/training_test.cc
// End-to-end learning on synthetic labelled frames: held-out patches are classified well above
// the class-prior baseline; patch labels, spatial co-occurrence counts (eq. 22) and the config
// parser are checked on small hand cases.
#include "engine/learn/training.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "engine/learn/synthetic_data.h"

namespace ul::learn {
namespace {

LearnConfig SyntheticConfig() {
  LearnConfig c;
  c.vocabulary.tau = 1.5f;  // standardised units: about one word per synthetic cluster
  return c;
}

TEST(TrainingTest, SyntheticClassificationBeatsPriorBaseline) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(6, 40, K, 6, 40, 0.1f, 17);
  const io::ClassMap map = SyntheticClassMap(K);
  std::vector<std::string> progress;
  auto trained = Train(std::span(frames).first(4), map, SyntheticConfig(),
                       [&](std::string_view m) { progress.emplace_back(m); });
  ASSERT_TRUE(trained.ok()) << trained.status().message();
  const TrainedModel& model = trained->model;
  const TrainingSummary& s = trained->summary;
  EXPECT_EQ(s.patches, 160u);
  EXPECT_GT(s.vocabulary_size, 10u);
  EXPECT_FALSE(progress.empty());
  EXPECT_NE(s.ToString(model.class_names).find("exemplars per class"), std::string::npos);
  double prior_total = 0.0;
  for (double p : model.class_priors) prior_total += p;
  EXPECT_NEAR(prior_total, 1.0, 1e-12);

  auto classifier = MakeClassifier(model);
  ASSERT_TRUE(classifier.ok());
  size_t correct = 0, total = 0;
  for (size_t f = 4; f < 6; ++f) {
    auto out = ClassifyFrame(model, *classifier, frames[f].features, frames[f].point_patch, frames[f].num_patches());
    ASSERT_TRUE(out.ok()) << out.status().message();
    for (size_t p = 0; p < frames[f].num_patches(); ++p) {
      const auto& post = out->posteriors[p];
      const auto best = static_cast<int32_t>(std::max_element(post.begin(), post.end()) - post.begin());
      correct += best == LabelPatch(frames[f].patch_raw_labels[p], map).majority;
      ++total;
    }
  }
  const double accuracy = static_cast<double>(correct) / static_cast<double>(total);
  const double baseline = *std::max_element(model.class_priors.begin(), model.class_priors.end());
  EXPECT_GT(accuracy, 0.9) << "baseline " << baseline;
  EXPECT_GT(accuracy, baseline + 0.4);
}

TEST(TrainingTest, RejectsBadFrames) {
  auto frames = SyntheticTrainingFrames(1, 5, 2, 2, 10, 0.0f, 3);
  frames[0].point_patch[3] = 99;
  auto r = Train(frames, SyntheticClassMap(2), SyntheticConfig());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("point 3 has patch 99"), std::string::npos) << r.status().message();
  frames = SyntheticTrainingFrames(1, 5, 2, 2, 10, 0.0f, 3);
  frames[0].features.pop_back();
  EXPECT_FALSE(Train(frames, SyntheticClassMap(2), SyntheticConfig()).ok());
  EXPECT_FALSE(Train({}, SyntheticClassMap(2), SyntheticConfig()).ok());
}

TEST(PatchLabelTest, MajorityPurityAndIgnore) {
  const io::ClassMap map = SyntheticClassMap(3);
  const std::vector<uint32_t> a = {1, 1, 2, 1, 0};
  const PatchLabel la = LabelPatch(a, map);
  EXPECT_EQ(la.majority, 0);
  EXPECT_FLOAT_EQ(la.purity, 0.6f);
  const std::vector<uint32_t> b = {0, 0, 0, 3};  // mostly ignore: unlabelled
  EXPECT_EQ(LabelPatch(b, map).majority, -1);
  EXPECT_EQ(LabelPatch({}, map).majority, -1);
  EXPECT_EQ(map.ClassOf(0x00050002u), 1);  // the high 16 bits (instance id) are not the class
}

TEST(SpatialCooccurrenceTest, CountsEdgesBetweenLabelledPatches) {
  SpatialCooccurrence s;
  s.num_classes = 2;
  const std::vector<int32_t> labels = {0, 0, 1, -1};
  const std::vector<std::pair<uint32_t, uint32_t>> edges = {{0, 1}, {1, 2}, {2, 3}, {0, 2}};
  ASSERT_TRUE(s.Add(edges, labels).ok());
  EXPECT_EQ(s.edges, 3u);
  EXPECT_EQ(s.counts, (std::vector<uint64_t>{1, 2, 2, 0}));
  EXPECT_EQ(s.per_class, (std::vector<uint64_t>{3, 2}));
  EXPECT_DOUBLE_EQ(s.Phi(0, 1), 2.0 / (3 + 2 - 2));
  EXPECT_DOUBLE_EQ(s.Phi(0, 0), 1.0 / (3 + 3 - 1));
  const std::vector<std::pair<uint32_t, uint32_t>> bad = {{0, 9}};
  EXPECT_FALSE(s.Add(bad, labels).ok());
}

TEST(LearnConfigTest, DefaultsRoundTripAndErrorsNameTheKey) {
  const LearnConfig d;
  EXPECT_FLOAT_EQ(d.sensor.true_positive, 0.35f);
  EXPECT_EQ(d.sensor.false_positive, 0.0f);
  EXPECT_DOUBLE_EQ(d.classifier.bailout.epsilon, 1e-6);
  EXPECT_DOUBLE_EQ(d.min_purity, 0.7);
  auto parsed = ParseLearnConfig(LearnConfigToJson(d));
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  EXPECT_EQ(LearnConfigToJson(*parsed), LearnConfigToJson(d));
  auto custom = ParseLearnConfig(R"({"quantiser": {"kind": "hnsw"}, "vocabulary": {"tau": 3.5}})");
  ASSERT_TRUE(custom.ok());
  EXPECT_EQ(custom->quantiser.kind, QuantiserKind::kHnsw);
  EXPECT_FLOAT_EQ(custom->vocabulary.tau, 3.5f);
  for (const char* bad : {R"({"vocabulary": {"tua": 1}})", R"({"sensor": {"true_positive": "x"}})",
                          R"({"quantiser": {"kind": "kdtree"}})", R"({"exemplars": {"min_purity": 2}})",
                          R"({"nonsense": {}})", "{"}) {
    auto r = ParseLearnConfig(bad);
    EXPECT_FALSE(r.ok()) << bad;
  }
  auto typo = ParseLearnConfig(R"({"vocabulary": {"tua": 1}})");
  EXPECT_NE(typo.status().message().find("vocabulary.tua"), std::string::npos) << typo.status().message();
}

TEST(LearnConfigTest, FrontEndSettingsParseRoundTripAndDefaultWhenAbsent) {
  // A stored config from before the front end was configurable has no such sections: defaults.
  auto old = ParseLearnConfig(R"({"vocabulary": {"tau": 2.6}})");
  ASSERT_TRUE(old.ok()) << old.status().message();
  const frontend::FrontendConfig defaults;
  EXPECT_EQ(old->frontend.superpixels.k, defaults.superpixels.k);
  EXPECT_EQ(old->frontend.patches.min_points, defaults.patches.min_points);
  auto custom = ParseLearnConfig(
      R"({"superpixels": {"k": 250, "sigma": 0.5, "min_size": 40, "weight_drop_bits": 0},
          "planes": {"cell_size_m": 1.0, "seed": 7}, "patches": {"min_points": 12}})");
  ASSERT_TRUE(custom.ok()) << custom.status().message();
  EXPECT_FLOAT_EQ(custom->frontend.superpixels.k, 250.0f);
  EXPECT_DOUBLE_EQ(custom->frontend.superpixels.sigma, 0.5);
  EXPECT_EQ(custom->frontend.superpixels.min_size, 40);
  EXPECT_EQ(custom->frontend.superpixels.weight_drop_bits, 0);
  EXPECT_FLOAT_EQ(custom->frontend.planes.cell_size_m, 1.0f);
  EXPECT_EQ(custom->frontend.planes.seed, 7u);
  EXPECT_EQ(custom->frontend.patches.min_points, 12);
  auto again = ParseLearnConfig(LearnConfigToJson(*custom));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(LearnConfigToJson(*again), LearnConfigToJson(*custom));
  for (const auto& [bad, key] : std::vector<std::pair<const char*, const char*>>{
           {R"({"superpixels": {"k": 0}})", "superpixels.k"},
           {R"({"superpixels": {"weight_drop_bits": 24}})", "superpixels.weight_drop_bits"},
           {R"({"superpixels": {"sigma": -1}})", "superpixels.sigma"},
           {R"({"planes": {"min_cell_points": 2}})", "planes.min_cell_points"},
           {R"({"planes": {"min_inlier_fraction": 1.5}})", "planes.min_inlier_fraction"},
           {R"({"patches": {"min_points": 0}})", "patches.min_points"},
           {R"({"patches": {"min_pts": 3}})", "patches.min_pts"}}) {
    auto r = ParseLearnConfig(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_NE(r.status().message().find(key), std::string::npos) << r.status().message();
  }
}

}  // namespace
}  // namespace ul::learn

// tests/engine/learn/training_test.cc
// End-to-end learning on synthetic labelled frames: held-out patches are classified well above
// the class-prior baseline; extending a model with more drives counts them as training on them
// would; patch labels, spatial co-occurrence counts (eq. 22) and the config parser are checked on
// small hand cases.
#include "engine/learn/training.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "engine/learn/exemplars.h"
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
  EXPECT_NE(s.ToString(model.class_names).find("quantiser recall@1"), std::string::npos);
  EXPECT_EQ(s.quantiser_recall.sampled, std::min<size_t>(s.points, 2000));
  EXPECT_GE(s.quantiser_recall.recall, 0.9);  // the seeded search on its own training points
  EXPECT_LE(s.quantiser_recall.recall, 1.0);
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

// The recall report compares with exact search: the flat kind is exact, so it scores 1; an IVF
// index probing one list of many misses some.
TEST(TrainingTest, QuantiserRecallIsExactForFlatAndBelowOneForACoarseIvf) {
  const auto frames = SyntheticTrainingFrames(3, 30, 3, 6, 40, 0.1f, 23);
  LearnConfig c = SyntheticConfig();
  c.quantiser.kind = QuantiserKind::kFlat;
  EXPECT_EQ(Train(frames, SyntheticClassMap(3), c).value().summary.quantiser_recall.recall, 1.0);
  c.quantiser.kind = QuantiserKind::kIvf;
  c.quantiser.ivf_nlist = 32;
  c.quantiser.ivf_nprobe = 1;
  const double ivf = Train(frames, SyntheticClassMap(3), c).value().summary.quantiser_recall.recall;
  EXPECT_GT(ivf, 0.3);
  EXPECT_LT(ivf, 1.0);
}

// Coverage counts the points farther than tau from their word: a plain recount here. On the
// clustered points themselves it is small (each one that was farther than tau from every word
// founded one; only the centres' drift to their points' mean leaves a few beyond).
TEST(TrainingTest, CoverageCountsThePointsBeyondTau) {
  const auto frames = SyntheticTrainingFrames(3, 30, 3, 6, 40, 0.1f, 23);
  LearnConfig c = SyntheticConfig();
  c.max_training_points = 0;
  const TrainingResult r = Train(frames, SyntheticClassMap(3), c).value();
  const TrainingSummary& s = r.summary;
  size_t beyond = 0, points = 0;
  for (const TrainingFrame& f : frames) {
    std::vector<float> x = f.features;
    const size_t d = r.model.standardiser.dim();
    r.model.standardiser.Apply(x.data(), x.size() / d);
    const std::vector<uint32_t> words = QuantiseFeatures(r.model, f.features).value();
    for (size_t i = 0; i < words.size(); ++i, ++points) {
      double d2 = 0.0;
      for (size_t k = 0; k < d; ++k) {
        const double diff = double(x[i * d + k]) - double(r.model.vocabulary.centres[words[i] * d + k]);
        d2 += diff * diff;
      }
      beyond += d2 > double(c.vocabulary.tau) * double(c.vocabulary.tau);
    }
  }
  EXPECT_EQ(s.coverage.points, points);
  EXPECT_EQ(s.coverage.beyond_radius, beyond);
  // SampledCoverage (label's, from raw rows) counts the same on every row, and every third row
  // of a frame as a recount of those rows does.
  VocabularyCoverage all_rows;
  for (const TrainingFrame& f : frames) {
    all_rows.Add(SampledCoverage(r.model, f.features, QuantiseFeatures(r.model, f.features).value(), 1));
  }
  EXPECT_EQ(all_rows.points, points);
  EXPECT_EQ(all_rows.beyond_radius, beyond);
  {
    const TrainingFrame& f = frames[0];
    const std::vector<uint32_t> words = QuantiseFeatures(r.model, f.features).value();
    const VocabularyCoverage thirds = SampledCoverage(r.model, f.features, words, 3);
    EXPECT_EQ(thirds.points, (words.size() + 2) / 3);
    size_t every_third_beyond = 0;
    for (size_t i = 0; i < words.size(); i += 3) {
      every_third_beyond += SampledCoverage(r.model, std::span(f.features).subspan(i * r.model.standardiser.dim(),
                                                                                     r.model.standardiser.dim()),
                                            std::span(words).subspan(i, 1), 1)
                                .beyond_radius;
    }
    EXPECT_EQ(thirds.beyond_radius, every_third_beyond);
  }
  EXPECT_EQ(s.coverage.tau, c.vocabulary.tau);
  EXPECT_NE(s.ToString({"a", "b", "c"}).find("coverage: "), std::string::npos) << s.ToString({"a", "b", "c"});
  // The seeded quantiser's misses (recall@1 ~0.9 on these clusters) count as well: a point given
  // a word other than its nearest mostly lies beyond tau. Exact search leaves only the drift.
  c.quantiser.kind = QuantiserKind::kFlat;
  const TrainingSummary exact = Train(frames, SyntheticClassMap(3), c).value().summary;
  EXPECT_LT(exact.coverage.share_beyond(), 0.05) << exact.ToString({"a", "b", "c"});
  EXPECT_LT(exact.coverage.beyond_radius, s.coverage.beyond_radius);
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

// Extending a model with more drives counts them as training on them would (priors, spatial
// counts, exemplar classes), keeps what the base learned (standardiser, vocabulary, tree), and
// makes each new exemplar the patch's observation under the base's own words.
TEST(ExtendModelTest, CountsTheNewDrivesAsTrainingOnThemWould) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(6, 40, K, 6, 40, 0.1f, 17);
  const io::ClassMap map = SyntheticClassMap(K);
  const TrainedModel base = Train(std::span(frames).first(3), map, SyntheticConfig()).value().model;
  const TrainedModel both = Train(frames, map, SyntheticConfig()).value().model;
  const auto added = std::span(frames).subspan(3);
  std::vector<std::string> progress;
  auto extended = ExtendModel(base, added, map, [&](std::string_view m) { progress.emplace_back(m); });
  ASSERT_TRUE(extended.ok()) << extended.status().message();
  const TrainedModel& m = extended->model;
  EXPECT_EQ(m.labelled_patches, both.labelled_patches);
  EXPECT_EQ(m.class_priors, both.class_priors);
  EXPECT_EQ(m.spatial.counts, both.spatial.counts);
  EXPECT_EQ(m.spatial.per_class, both.spatial.per_class);
  EXPECT_EQ(m.spatial.edges, both.spatial.edges);
  EXPECT_EQ(m.exemplar_model.exemplars.exemplar_class, both.exemplar_model.exemplars.exemplar_class);
  EXPECT_EQ(m.vocabulary.centres, base.vocabulary.centres);
  EXPECT_EQ(m.standardiser.mean, base.standardiser.mean);
  EXPECT_EQ(m.exemplar_model.tree.parent, base.exemplar_model.tree.parent);
  EXPECT_EQ(m.exemplar_model.tree.p_z1, base.exemplar_model.tree.p_z1);
  EXPECT_EQ(m.training_observations, base.training_observations);
  const size_t E0 = base.exemplar_model.exemplars.num_exemplars();
  ASSERT_GT(m.exemplar_model.exemplars.num_exemplars(), E0);
  for (size_t i = 0; i < E0; ++i) {
    ASSERT_EQ(ExemplarWords(m.exemplar_model.exemplars, i), ExemplarWords(base.exemplar_model.exemplars, i));
  }
  // The first added exemplar is the first patch of the first added frame that has points and
  // reaches the purity: its words by the base's standardiser and quantiser.
  const TrainingFrame& f = added[0];
  const std::vector<uint32_t> words = QuantiseFeatures(base, f.features).value();
  const Observations obs = ObservationsFromPointWords(words, f.point_patch, f.num_patches(),
                                                      static_cast<uint32_t>(base.vocabulary.size()));
  size_t p = 0;
  while (p < f.num_patches() && (obs.row(p).empty() || LabelPatch(f.patch_raw_labels[p], map).purity <
                                                             base.config.min_purity)) {
    ++p;
  }
  ASSERT_LT(p, f.num_patches());
  const auto row = obs.row(p);
  EXPECT_EQ(ExemplarWords(m.exemplar_model.exemplars, E0), std::vector<uint32_t>(row.begin(), row.end()));

  const ExtensionSummary& s = extended->summary;
  EXPECT_EQ(s.frames, 3u);
  EXPECT_EQ(s.patches, 120u);
  size_t added_exemplars = 0;
  for (size_t k = 0; k < K; ++k) {
    added_exemplars += s.exemplars_added[k];
    EXPECT_EQ(s.priors_before[k], base.class_priors[k]);
    EXPECT_EQ(s.priors_after[k], both.class_priors[k]);
  }
  EXPECT_EQ(E0 + added_exemplars, m.exemplar_model.exemplars.num_exemplars());
  EXPECT_NE(s.ToString(m.class_names).find("exemplars added: c0=+"), std::string::npos) << s.ToString(m.class_names);
  EXPECT_FALSE(progress.empty());
  // It saves, loads and classifies like any model.
  auto loaded = ParseModel(SerializeModel(m), "extended.ulm");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  auto classifier = MakeClassifier(*loaded);
  ASSERT_TRUE(classifier.ok()) << classifier.status().message();
  EXPECT_TRUE(ClassifyFrame(*loaded, *classifier, f.features, f.point_patch, f.num_patches()).ok());
}

// The extension reports how well the base's words cover the new drive: a drive like the base's
// mostly within tau, one whose features lie far from every word (here moved by 100 standard
// deviations in the first dimension) entirely beyond it.
TEST(ExtendModelTest, ReportsHowWellTheBasesWordsCoverTheNewDrive) {
  const size_t K = 3;
  const auto frames = SyntheticTrainingFrames(4, 30, K, 6, 40, 0.1f, 29);
  const io::ClassMap map = SyntheticClassMap(K);
  const TrainedModel base = Train(std::span(frames).first(2), map, SyntheticConfig()).value().model;
  const std::vector<TrainingFrame> alike(frames.begin() + 2, frames.end());
  const ExtensionSummary like = ExtendModel(base, alike, map).value().summary;
  EXPECT_EQ(like.coverage.points, like.points);
  EXPECT_LT(like.coverage.share_beyond(), 0.5);
  std::vector<TrainingFrame> unlike = alike;
  const size_t d = base.standardiser.dim();
  for (TrainingFrame& f : unlike) {
    for (size_t i = 0; i < f.features.size(); i += d) f.features[i] += 100.0f / base.standardiser.inv_std[0];
  }
  const ExtensionSummary far = ExtendModel(base, unlike, map).value().summary;
  EXPECT_EQ(far.coverage.beyond_radius, far.points);
  EXPECT_NE(far.ToString(base.class_names).find("coverage by the model's words: 100.0% of"), std::string::npos)
      << far.ToString(base.class_names);
}

TEST(ExtendModelTest, RefusesAnotherClassMapOldFilesAndFramesItCannotUse) {
  const size_t K = 3;
  const auto frames = SyntheticTrainingFrames(3, 20, K, 4, 30, 0.1f, 5);
  const TrainedModel base = Train(std::span(frames).first(2), SyntheticClassMap(K), SyntheticConfig()).value().model;
  const auto added = std::span(frames).subspan(2);
  auto expect_error = [](const Result<ExtensionResult>& r, ErrorCode code, const std::string& needle) {
    ASSERT_FALSE(r.ok()) << needle;
    EXPECT_EQ(r.status().code(), code) << r.status().message();
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  };
  expect_error(ExtendModel(base, added, SyntheticClassMap(K + 1)), ErrorCode::kInvalidArgument,
               "is not the model's");
  TrainedModel version2 = base;
  version2.labelled_patches.clear();
  expect_error(ExtendModel(version2, added, SyntheticClassMap(K)), ErrorCode::kUnsupported, "retrain it");
  auto narrow = SyntheticTrainingFrames(1, 5, K, 2, 10, 0.0f, 3);
  narrow[0].feature_dim = 5;
  narrow[0].features.resize(narrow[0].num_points() * 5);
  expect_error(ExtendModel(base, narrow, SyntheticClassMap(K)), ErrorCode::kInvalidArgument,
               "feature dimension 5, the model's is 35");
  auto unlabelled = std::vector<TrainingFrame>(added.begin(), added.end());
  for (auto& patch : unlabelled[0].patch_raw_labels) std::fill(patch.begin(), patch.end(), 0u);  // all ignore
  expect_error(ExtendModel(base, unlabelled, SyntheticClassMap(K)), ErrorCode::kInvalidArgument, "nothing to add");
  expect_error(ExtendModel(base, {}, SyntheticClassMap(K)), ErrorCode::kInvalidArgument, "no training frames");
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

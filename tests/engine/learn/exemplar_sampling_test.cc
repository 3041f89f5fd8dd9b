// tests/engine/learn/exemplar_sampling_test.cc
// The bound on a class's exemplars (config "exemplars.max_per_class"): the sample is uniform
// within each class and in training order; training with it keeps every count the priors and
// the MRF learn from; extending a bounded model keeps the bound.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <nlohmann/json.hpp>
#include <random>

#include "engine/io/checksum.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/training.h"

namespace ul::learn {
namespace {

LearnConfig SyntheticConfig(uint64_t max_per_class) {
  LearnConfig c;
  c.vocabulary.tau = 1.5f;  // standardised units: about one word per synthetic cluster
  c.max_exemplars_per_class = max_per_class;
  return c;
}

TEST(SampleExemplarCandidatesTest, KeepsAllUnderTheBoundElseAUniformSampleInTrainingOrder) {
  // 50 candidates of class 0, 10 of class 1, none of class 2, shuffled together.
  std::vector<uint16_t> classes(50, 0);
  classes.insert(classes.end(), 10, 1);
  std::shuffle(classes.begin(), classes.end(), std::mt19937_64(3));
  const std::vector<uint64_t> room = {20, 100, 5};
  const std::vector<uint32_t> kept = SampleExemplarCandidates(classes, room, 1);
  EXPECT_TRUE(std::is_sorted(kept.begin(), kept.end()));
  EXPECT_EQ(std::adjacent_find(kept.begin(), kept.end()), kept.end());  // each once
  size_t per_class[3] = {0, 0, 0};
  for (const uint32_t i : kept) ++per_class[classes[i]];
  EXPECT_EQ(per_class[0], 20u);
  EXPECT_EQ(per_class[1], 10u);  // all of a class under its bound
  EXPECT_EQ(per_class[2], 0u);
  EXPECT_EQ(SampleExemplarCandidates(classes, room, 1), kept);  // deterministic in the seed
  EXPECT_NE(SampleExemplarCandidates(classes, room, 2), kept);
  EXPECT_TRUE(SampleExemplarCandidates(classes, std::vector<uint64_t>{0, 0, 0}, 1).empty());

  // Uniform: over 2,000 seeds every class-0 candidate is kept in ~20 / 50 of them (binomial
  // sd 0.011; the seeds are fixed, so this cannot flake).
  std::vector<size_t> times_kept(classes.size(), 0);
  constexpr size_t kSeeds = 2000;
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    for (const uint32_t i : SampleExemplarCandidates(classes, room, seed)) ++times_kept[i];
  }
  for (size_t i = 0; i < classes.size(); ++i) {
    const double share = double(times_kept[i]) / kSeeds;
    if (classes[i] == 0) {
      EXPECT_NEAR(share, 0.4, 0.05) << "candidate " << i;
    } else {
      EXPECT_EQ(share, 1.0);
    }
  }
}

TEST(SampleExemplarCandidatesTest, RoomUnderTheBoundIsWhatEachClassMayStillTake) {
  const std::vector<size_t> held = {3, 5, 0, 9};
  EXPECT_EQ(RoomUnderBound(4, held), (std::vector<uint64_t>{1, 0, 4, 0}));
  EXPECT_EQ(RoomUnderBound(0, held), std::vector<uint64_t>(4, UINT64_MAX));  // no bound
}

TEST(ExemplarBoundTest, TrainingSamplesEachClassAndKeepsWhatThePriorsAndTheMrfCount) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(6, 40, K, 6, 40, 0.1f, 17);
  const io::ClassMap map = SyntheticClassMap(K);
  const TrainingResult all = Train(frames, map, SyntheticConfig(0)).value();
  constexpr uint64_t kBound = 30;
  std::vector<std::string> progress;
  const TrainingResult bounded =
      Train(frames, map, SyntheticConfig(kBound), [&](std::string_view m) { progress.emplace_back(m); }).value();
  const kernels::ExemplarSet& a = all.model.exemplar_model.exemplars;
  const kernels::ExemplarSet& b = bounded.model.exemplar_model.exemplars;
  const std::vector<size_t> all_per_class = ExemplarsPerClass(a, K), per_class = ExemplarsPerClass(b, K);
  bool some_class_sampled = false;
  for (size_t k = 0; k < K; ++k) {
    EXPECT_EQ(per_class[k], std::min<size_t>(all_per_class[k], kBound)) << "class " << k;
    some_class_sampled |= all_per_class[k] > kBound;
  }
  ASSERT_TRUE(some_class_sampled);  // else the test shows nothing
  EXPECT_EQ(bounded.summary.exemplar_candidates, a.num_exemplars());
  EXPECT_EQ(all.summary.exemplar_candidates, a.num_exemplars());
  // Everything but the exemplars is learned from every patch.
  EXPECT_EQ(bounded.model.labelled_patches, all.model.labelled_patches);
  EXPECT_EQ(bounded.model.class_priors, all.model.class_priors);
  EXPECT_EQ(bounded.model.spatial.counts, all.model.spatial.counts);
  EXPECT_EQ(bounded.model.vocabulary.centres, all.model.vocabulary.centres);
  EXPECT_EQ(bounded.model.exemplar_model.tree.parent, all.model.exemplar_model.tree.parent);
  // The kept exemplars are the unbounded model's, in the same order (a subsequence).
  size_t j = 0;
  for (size_t i = 0; i < b.num_exemplars(); ++i, ++j) {
    while (j < a.num_exemplars() &&
           (a.exemplar_class[j] != b.exemplar_class[i] || ExemplarWords(a, j) != ExemplarWords(b, i))) {
      ++j;
    }
    ASSERT_LT(j, a.num_exemplars()) << "exemplar " << i << " is not one of the unbounded model's, in order";
  }
  const std::string summary = bounded.summary.ToString(bounded.model.class_names);
  EXPECT_NE(summary.find("of " + std::to_string(a.num_exemplars()) + " candidates; at most 30 a class"),
            std::string::npos)
      << summary;
  EXPECT_NE(progress.back().find("exemplars.max_per_class"), std::string::npos) << progress.back();
  EXPECT_EQ(all.summary.ToString(all.model.class_names).find("at most"), std::string::npos);
  // The bound is stored with the model, for `train --extend`.
  const TrainedModel loaded = ParseModel(SerializeModel(bounded.model), "bounded.ulm").value();
  EXPECT_EQ(loaded.config.max_exemplars_per_class, kBound);
}

TEST(ExemplarBoundTest, ExtendingKeepsTheBasesBoundAndSaysWhichClassesAreFull) {
  const size_t K = 4;
  const auto frames = SyntheticTrainingFrames(6, 40, K, 6, 40, 0.1f, 17);
  const io::ClassMap map = SyntheticClassMap(K);
  constexpr uint64_t kBound = 20;
  const TrainedModel base = Train(std::span(frames).first(3), map, SyntheticConfig(kBound)).value().model;
  const std::vector<size_t> before = ExemplarsPerClass(base.exemplar_model.exemplars, K);
  const ExtensionResult extended = ExtendModel(base, std::span(frames).subspan(3), map).value();
  const ExtensionSummary& s = extended.summary;
  const std::vector<size_t> after = ExemplarsPerClass(extended.model.exemplar_model.exemplars, K);
  bool some_full = false, some_room = false;
  for (size_t k = 0; k < K; ++k) {
    EXPECT_EQ(after[k], std::min<size_t>(before[k] + s.candidates_per_class[k], kBound)) << "class " << k;
    EXPECT_EQ(s.exemplars_added[k], after[k] - before[k]);
    some_full |= before[k] == kBound && s.candidates_per_class[k] > 0;
    some_room |= before[k] < kBound && s.candidates_per_class[k] > 0;
  }
  ASSERT_TRUE(some_full && some_room);  // both cases met, else the test shows little
  // The base's exemplars come first, unchanged.
  for (size_t i = 0; i < base.exemplar_model.exemplars.num_exemplars(); ++i) {
    ASSERT_EQ(ExemplarWords(extended.model.exemplar_model.exemplars, i), ExemplarWords(base.exemplar_model.exemplars, i));
  }
  const std::string summary = s.ToString(base.class_names);
  EXPECT_NE(summary.find("reached the model's 20 exemplars a class"), std::string::npos) << summary;
  // Without a bound, every candidate is added.
  const TrainedModel unbounded = Train(std::span(frames).first(3), map, SyntheticConfig(0)).value().model;
  const ExtensionResult all = ExtendModel(unbounded, std::span(frames).subspan(3), map).value();
  size_t added = 0;
  for (size_t k = 0; k < K; ++k) added += all.summary.exemplars_added[k];
  EXPECT_EQ(added, all.summary.exemplar_candidates);
  EXPECT_EQ(all.summary.ToString(base.class_names).find("reached the model's"), std::string::npos);
}

TEST(ExemplarBoundTest, ConfigKeysParseRoundTripAndRejectTheWrongType) {
  const LearnConfig c = ParseLearnConfig(R"({"exemplars": {"max_per_class": 500, "seed": 3}})").value();
  EXPECT_EQ(c.max_exemplars_per_class, 500u);
  EXPECT_EQ(c.exemplar_seed, 3u);
  EXPECT_DOUBLE_EQ(c.min_purity, 0.7);
  const LearnConfig back = ParseLearnConfig(LearnConfigToJson(c)).value();
  EXPECT_EQ(back.max_exemplars_per_class, 500u);
  EXPECT_EQ(back.exemplar_seed, 3u);
  const auto bad = ParseLearnConfig(R"({"exemplars": {"max_per_class": "all"}})");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("exemplars.max_per_class"), std::string::npos) << bad.status().message();
}

// A model file written before the key existed stores a config without it, and kept every
// candidate: it loads unbounded (so `train --extend` does not bound it by today's default).
TEST(ExemplarBoundTest, AModelStoredBeforeTheBoundExistedLoadsWithNone) {
  const size_t K = 3;
  const auto frames = SyntheticTrainingFrames(2, 20, K, 4, 30, 0.1f, 5);
  const TrainedModel model = Train(frames, SyntheticClassMap(K), SyntheticConfig(7)).value().model;
  const std::string good = SerializeModel(model);
  // The payload (after the 28-byte header) opens with the config: a uint64 length, then the JSON.
  constexpr size_t kHeader = 28;
  uint64_t length = 0;
  std::memcpy(&length, good.data() + kHeader, sizeof(length));
  nlohmann::json config = nlohmann::json::parse(good.substr(kHeader + 8, length));
  ASSERT_EQ(config["exemplars"]["max_per_class"], 7);
  config["exemplars"].erase("max_per_class");
  const std::string old_config = config.dump(2);
  std::string payload(8, '\0');
  const uint64_t old_length = old_config.size();
  std::memcpy(payload.data(), &old_length, sizeof(old_length));
  payload += old_config + good.substr(kHeader + 8 + length);
  std::string file = good.substr(0, kHeader);
  const uint64_t size = payload.size(), checksum = io::Fnv1a64(payload);
  std::memcpy(file.data() + 12, &size, sizeof(size));
  std::memcpy(file.data() + 20, &checksum, sizeof(checksum));
  const auto loaded = ParseModel(file + payload, "old.ulm");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ(loaded->config.max_exemplars_per_class, 0u);
  EXPECT_EQ(ParseModel(good, "new.ulm").value().config.max_exemplars_per_class, 7u);
  // A config file the user writes without the key gets the default.
  EXPECT_EQ(ParseLearnConfig("{}").value().max_exemplars_per_class, LearnConfig{}.max_exemplars_per_class);
  EXPECT_GT(LearnConfig{}.max_exemplars_per_class, 0u);
}

}  // namespace
}  // namespace ul::learn

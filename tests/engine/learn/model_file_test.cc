// tests/engine/learn/model_file_test.cc
// The .ulm model file: save -> load -> classify gives bit-identical posteriors (every table is
// stored as raw bytes, the FAISS index too); truncated, bit-flipped, wrong-magic and
// wrong-version files fail with a message naming the fault; version-2 files (no labelled-patch
// counts) still load; online appends survive a save.
#include "engine/learn/model_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>

#include "engine/io/checksum.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/training.h"
#include "tests/testing/shared_data.h"

namespace ul::learn {
namespace {

struct Fixture {
  std::vector<TrainingFrame> frames;
  TrainedModel model;
};

Fixture TrainWith(QuantiserKind kind) {
  Fixture x;
  x.frames = SyntheticTrainingFrames(3, 30, 3, 5, 30, 0.1f, 8);
  LearnConfig c;
  c.vocabulary.tau = 1.5f;
  c.quantiser.kind = kind;
  auto r = Train(std::span(x.frames).first(2), SyntheticClassMap(3), c);
  UL_CHECK(r.ok());
  x.model = std::move(r->model);
  return x;
}

const Fixture& Trained() {
  static const Fixture f = TrainWith(QuantiserKind::kHnsw);  // the stored index must reproduce the assignments
  return f;
}

std::vector<std::vector<double>> Classify(const TrainedModel& m, const TrainingFrame& f) {
  auto c = MakeClassifier(m);
  EXPECT_TRUE(c.ok());
  auto out = ClassifyFrame(m, *c, f.features, f.point_patch, f.num_patches());
  EXPECT_TRUE(out.ok());
  return out->posteriors;
}

// Both models classify `frame` to bit-identical posteriors.
void ExpectSamePosteriors(const TrainedModel& a, const TrainedModel& b, const TrainingFrame& frame) {
  const auto want = Classify(a, frame);
  const auto got = Classify(b, frame);
  ASSERT_EQ(want.size(), got.size());
  for (size_t p = 0; p < want.size(); ++p) {
    ASSERT_EQ(want[p].size(), got[p].size());
    EXPECT_EQ(std::memcmp(want[p].data(), got[p].data(), want[p].size() * sizeof(double)), 0) << "patch " << p;
  }
}

TEST(ModelFileTest, SaveLoadClassifyIsBitIdentical) {
  const Fixture& f = Trained();
  const auto dir = ul::testing::MakeTempDir("learn_model");
  const auto path = dir / "model.ulm";
  ASSERT_TRUE(SaveModel(f.model, path).ok());
  auto loaded = LoadModel(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ(loaded->class_names, f.model.class_names);
  EXPECT_EQ(loaded->spatial.counts, f.model.spatial.counts);
  EXPECT_EQ(SerializeModel(*loaded), SerializeModel(f.model));
  ExpectSamePosteriors(f.model, *loaded, f.frames[2]);
}

// The front end's settings travel in the stored config, for label, tune and classify to use.
TEST(ModelFileTest, FrontEndSettingsRoundTrip) {
  TrainedModel model = Trained().model;
  model.config.frontend.superpixels.k = 123.0f;
  model.config.frontend.planes.cell_size_m = 0.5f;
  model.config.frontend.patches.min_points = 9;
  auto loaded = ParseModel(SerializeModel(model), "frontend.ulm");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_FLOAT_EQ(loaded->config.frontend.superpixels.k, 123.0f);
  EXPECT_FLOAT_EQ(loaded->config.frontend.planes.cell_size_m, 0.5f);
  EXPECT_EQ(loaded->config.frontend.patches.min_points, 9);
}

// The default quantiser stores its centre graph, not a FAISS index.
TEST(ModelFileTest, SeededQuantiserRoundTrips) {
  ASSERT_EQ(LearnConfig{}.quantiser.kind, QuantiserKind::kSeeded);
  const Fixture f = TrainWith(QuantiserKind::kSeeded);
  auto loaded = ParseModel(SerializeModel(f.model), "seeded.ulm");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ(loaded->quantiser.config().kind, QuantiserKind::kSeeded);
  EXPECT_EQ(SerializeModel(*loaded), SerializeModel(f.model));
  ExpectSamePosteriors(f.model, *loaded, f.frames[2]);
}

TEST(ModelFileTest, DamagedFilesFailCleanly) {
  const std::string good = SerializeModel(Trained().model);
  auto expect_error = [](const std::string& bytes, ErrorCode code, const std::string& needle) {
    auto r = ParseModel(bytes, "m.ulm");
    ASSERT_FALSE(r.ok()) << needle;
    EXPECT_EQ(r.status().code(), code) << r.status().message();
    EXPECT_NE(r.status().message().find("m.ulm"), std::string::npos);
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  };
  expect_error(good.substr(0, 10), ErrorCode::kCorruptData, "header");
  expect_error(good.substr(0, good.size() / 2), ErrorCode::kCorruptData, "truncated");
  expect_error(good.substr(0, good.size() - 1), ErrorCode::kCorruptData, "truncated");
  std::string flipped = good;
  flipped[good.size() / 3] ^= 0x10;
  expect_error(flipped, ErrorCode::kCorruptData, "checksum");
  std::string magic = good;
  magic[0] = 'X';
  expect_error(magic, ErrorCode::kCorruptData, "magic");
  std::string version = good;
  version[8] = 7;
  expect_error(version, ErrorCode::kUnsupported, "version 7");
  expect_error(version, ErrorCode::kUnsupported, "newer urbanlabel");
  version[8] = 1;  // the format before the seeded quantiser
  expect_error(version, ErrorCode::kUnsupported, "version 1");
  expect_error(version, ErrorCode::kUnsupported, "retrain it with `urbanlabel train`");
  expect_error(good + "x", ErrorCode::kCorruptData, "padded");
  EXPECT_EQ(LoadModel("/nonexistent/model.ulm").status().code(), ErrorCode::kNotFound);
}

TEST(ModelFileTest, LabelledPatchCountsRoundTripAndVersion2FilesStillLoad) {
  const Fixture& f = Trained();
  ASSERT_EQ(f.model.labelled_patches.size(), f.model.class_names.size());
  auto loaded = ParseModel(SerializeModel(f.model), "v3.ulm");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ(loaded->labelled_patches, f.model.labelled_patches);

  auto old = ParseModel(internal::SerializeModelAsVersion(f.model, 2), "v2.ulm");
  ASSERT_TRUE(old.ok()) << old.status().message();
  EXPECT_TRUE(old->labelled_patches.empty());
  EXPECT_EQ(old->class_priors, f.model.class_priors);
  ExpectSamePosteriors(f.model, *old, f.frames[2]);  // it labels as before; only ExtendModel needs counts

  // Version 3 packs two levels into one bit each (SPEC section 3), version 2 took a byte.
  const size_t level_bytes = f.model.exemplar_model.exemplars.levels.size();
  EXPECT_EQ(internal::SerializeModelAsVersion(f.model, 2).size() - SerializeModel(f.model).size(),
            level_bytes - (level_bytes + 7) / 8 - sizeof(uint64_t) * (1 + f.model.labelled_patches.size()));

  TrainedModel disagree = f.model;
  disagree.labelled_patches[0] += 5;
  auto r = ParseModel(SerializeModel(disagree), "m.ulm");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kCorruptData);
  EXPECT_NE(r.status().message().find("priors and the labelled patches"), std::string::npos) << r.status().message();
}

// Multi-level exemplars (online updates, SPEC section 3) pack into 1-4 bits a level, entries
// crossing byte boundaries at 3 bits; both formats give every level back.
TEST(ModelFileTest, PackedLevelsRoundTripForEveryLevelCount) {
  std::mt19937 rng(5);
  for (uint32_t L : {1u, 2u, 3u, 4u, 5u, 8u, 9u, 16u}) {
    SCOPED_TRACE(L);
    TrainedModel m = Trained().model;
    auto& e = m.exemplar_model.exemplars;
    e.num_levels = L;
    e.level_pe1.resize(size_t{e.num_words} * L);
    for (size_t i = 0; i < e.level_pe1.size(); ++i) e.level_pe1[i] = 0.05f + 0.9f * static_cast<float>(i % L) / L;
    for (uint8_t& level : e.levels) level = static_cast<uint8_t>(rng() % L);
    for (uint32_t version : {2u, 3u}) {
      auto loaded = ParseModel(internal::SerializeModelAsVersion(m, version), "levels.ulm");
      ASSERT_TRUE(loaded.ok()) << "version " << version << ": " << loaded.status().message();
      EXPECT_EQ(loaded->exemplar_model.exemplars.levels, e.levels) << "version " << version;
    }
  }
}

// Damage that the checksum does not catch (a file written wrong, or crafted): bytes of the
// payload flipped, overwritten with large or random words, deleted or cut, and the header's size
// and checksum made to match. Every parse gives an error naming the file, or a model that builds
// a classifier and classifies a frame (or refuses with a Status): no crash, UL_CHECK or
// exception (assertions are on in the test build). Fixed seeds; a few seconds.
class ModelFileDamageTest : public ::testing::TestWithParam<QuantiserKind> {};

TEST_P(ModelFileDamageTest, ChecksummedDamageFailsCleanlyOrStillClassifies) {
  const Fixture f = GetParam() == QuantiserKind::kHnsw ? Trained() : TrainWith(GetParam());
  const std::string good = SerializeModel(f.model);
  constexpr size_t kHeader = 28;
  std::mt19937_64 rng(29);
  size_t parsed = 0;
  for (int round = 0; round < 300; ++round) {
    std::string payload = good.substr(kHeader);
    const size_t at = rng() % payload.size();
    switch (round % 4) {
      case 0:
        payload[at] = static_cast<char>(payload[at] ^ (1 << (rng() % 8)));
        break;
      case 1: {  // a count or size made huge, or a word made random
        const uint64_t word = round % 8 == 1 ? ~uint64_t{0} >> (rng() % 40) : rng();
        std::memcpy(payload.data() + at, &word, std::min(sizeof(word), payload.size() - at));
        break;
      }
      case 2:
        payload.erase(at, 1 + rng() % 16);
        break;
      default:
        payload.resize(at);
        break;
    }
    std::string file = good.substr(0, kHeader);
    const uint64_t size = payload.size(), checksum = io::Fnv1a64(payload);
    std::memcpy(file.data() + 12, &size, sizeof(size));
    std::memcpy(file.data() + 20, &checksum, sizeof(checksum));
    auto model = ParseModel(file + payload, "fuzzed.ulm");
    if (!model.ok()) {
      EXPECT_NE(model.status().message().find("fuzzed.ulm"), std::string::npos) << model.status().message();
      continue;
    }
    ++parsed;
    auto classifier = MakeClassifier(*model);
    if (!classifier.ok()) continue;
    const TrainingFrame& frame = f.frames[2];
    auto out = ClassifyFrame(*model, *classifier, frame.features, frame.point_patch, frame.num_patches());
    if (!out.ok()) continue;
    for (const auto& posterior : out->posteriors) {
      for (double p : posterior) EXPECT_TRUE(p >= 0.0 && p <= 1.0) << "round " << round << ": posterior " << p;
    }
  }
  EXPECT_GT(parsed, 0u);  // some damage lands where the parser cannot see it (a float, a count of words)
}

INSTANTIATE_TEST_SUITE_P(EveryQuantiser, ModelFileDamageTest,
                         ::testing::Values(QuantiserKind::kSeeded, QuantiserKind::kFlat, QuantiserKind::kHnsw,
                                           QuantiserKind::kIvf),
                         [](const auto& info) { return std::string(QuantiserKindName(info.param)); });

TEST(ModelFileTest, OnlineAppendSurvivesSave) {
  TrainedModel m = ParseModel(SerializeModel(Trained().model), "copy").value();
  auto c = MakeClassifier(m);
  ASSERT_TRUE(c.ok());
  const std::vector<uint32_t> z = {0, 2, 4};
  ASSERT_TRUE(c->AddExemplar(z, 1).ok());
  m.exemplar_model = c->model();
  auto again = ParseModel(SerializeModel(m), "appended");
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_EQ(again->exemplar_model.exemplars.num_exemplars(), Trained().model.exemplar_model.exemplars.num_exemplars() + 1);
}

}  // namespace
}  // namespace ul::learn

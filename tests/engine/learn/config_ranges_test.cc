// Every range-checked section's ranges are one check (Validate...Config: the front end's
// superpixels, planes, patches; learn's vocabulary, quantiser, chow_liu, classifier, sensor,
// exemplars) shared by its
// stage and the learn config parser: every value just outside a range is refused by all three
// (the parser naming "section.key", the stage naming "key ="), and every value on a range's edge
// is accepted by the parser and the check.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "engine/frontend/frontend.h"
#include "engine/learn/chow_liu.h"
#include "engine/learn/classifier.h"
#include "engine/learn/config.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/training.h"
#include "engine/learn/vocabulary.h"

namespace ul::learn {
namespace {

struct Setting {
  const char* section;  ///< a section of LearnConfig's JSON ("superpixels", ..., "classifier")
  const char* key;
  const char* json_value;
  std::function<void(LearnConfig*)> set;  ///< the same value in the struct
  bool in_range;  ///< on the range's edge (accepted), else just outside it (refused)
};

#define UL_SET(field, value) [](LearnConfig* c) { c->field = value; }

const std::vector<Setting>& Settings() {
  static const std::vector<Setting> settings = {
      {"superpixels", "sigma", "-0.5", UL_SET(frontend.superpixels.sigma, -0.5), false},
      {"superpixels", "sigma", "0", UL_SET(frontend.superpixels.sigma, 0.0), true},
      {"superpixels", "sigma", "100", UL_SET(frontend.superpixels.sigma, 100.0), true},
      {"superpixels", "sigma", "100.5", UL_SET(frontend.superpixels.sigma, 100.5), false},
      {"superpixels", "k", "0", UL_SET(frontend.superpixels.k, 0.0f), false},
      {"superpixels", "k", "-3", UL_SET(frontend.superpixels.k, -3.0f), false},
      {"superpixels", "min_size", "-1", UL_SET(frontend.superpixels.min_size, -1), false},
      {"superpixels", "min_size", "0", UL_SET(frontend.superpixels.min_size, 0), true},
      {"superpixels", "weight_drop_bits", "-1", UL_SET(frontend.superpixels.weight_drop_bits, -1), false},
      {"superpixels", "weight_drop_bits", "0", UL_SET(frontend.superpixels.weight_drop_bits, 0), true},
      {"superpixels", "weight_drop_bits", "23", UL_SET(frontend.superpixels.weight_drop_bits, 23), true},
      {"superpixels", "weight_drop_bits", "24", UL_SET(frontend.superpixels.weight_drop_bits, 24), false},
      {"planes", "cell_size_m", "0", UL_SET(frontend.planes.cell_size_m, 0.0f), false},
      {"planes", "min_cell_points", "2", UL_SET(frontend.planes.min_cell_points, 2), false},
      {"planes", "min_cell_points", "3", UL_SET(frontend.planes.min_cell_points, 3), true},
      {"planes", "max_iterations", "0", UL_SET(frontend.planes.max_iterations, 0), false},
      {"planes", "max_iterations", "1", UL_SET(frontend.planes.max_iterations, 1), true},
      {"planes", "max_scoring_points", "2", UL_SET(frontend.planes.max_scoring_points, 2), false},
      {"planes", "max_scoring_points", "3", UL_SET(frontend.planes.max_scoring_points, 3), true},
      {"planes", "max_scoring_points", "256", UL_SET(frontend.planes.max_scoring_points, 256), true},
      {"planes", "max_scoring_points", "257", UL_SET(frontend.planes.max_scoring_points, 257), false},
      {"planes", "noise_sigma_m", "0", UL_SET(frontend.planes.noise_sigma_m, 0.0f), false},
      {"planes", "min_inlier_fraction", "0", UL_SET(frontend.planes.min_inlier_fraction, 0.0f), false},
      {"planes", "min_inlier_fraction", "1", UL_SET(frontend.planes.min_inlier_fraction, 1.0f), true},
      {"planes", "min_inlier_fraction", "1.01", UL_SET(frontend.planes.min_inlier_fraction, 1.01f), false},
      {"planes", "max_rms_m", "0", UL_SET(frontend.planes.max_rms_m, 0.0f), false},
      {"planes", "merge_angle_deg", "-1", UL_SET(frontend.planes.merge_angle_deg, -1.0f), false},
      {"planes", "merge_angle_deg", "0", UL_SET(frontend.planes.merge_angle_deg, 0.0f), true},
      {"planes", "merge_angle_deg", "90", UL_SET(frontend.planes.merge_angle_deg, 90.0f), true},
      {"planes", "merge_angle_deg", "90.5", UL_SET(frontend.planes.merge_angle_deg, 90.5f), false},
      {"planes", "merge_offset_m", "-0.01", UL_SET(frontend.planes.merge_offset_m, -0.01f), false},
      {"planes", "merge_offset_m", "0", UL_SET(frontend.planes.merge_offset_m, 0.0f), true},
      {"patches", "min_points", "0", UL_SET(frontend.patches.min_points, 0), false},
      {"patches", "min_points", "1", UL_SET(frontend.patches.min_points, 1), true},
      {"vocabulary", "tau", "0", UL_SET(vocabulary.tau, 0.0f), false},
      {"vocabulary", "tau", "-1", UL_SET(vocabulary.tau, -1.0f), false},
      {"vocabulary", "tau", "1e-6", UL_SET(vocabulary.tau, 1e-6f), true},
      {"vocabulary", "learning_rate", "-0.01", UL_SET(vocabulary.learning_rate, -0.01f), false},
      {"vocabulary", "learning_rate", "0", UL_SET(vocabulary.learning_rate, 0.0f), true},
      {"vocabulary", "learning_rate", "1", UL_SET(vocabulary.learning_rate, 1.0f), true},
      {"vocabulary", "learning_rate", "1.01", UL_SET(vocabulary.learning_rate, 1.01f), false},
      {"vocabulary", "batch_size", "0", UL_SET(vocabulary.batch_size, 0u), false},
      {"vocabulary", "batch_size", "1", UL_SET(vocabulary.batch_size, 1u), true},
      {"quantiser", "hnsw_m", "1", UL_SET(quantiser.hnsw_m, 1), false},
      {"quantiser", "hnsw_m", "2", UL_SET(quantiser.hnsw_m, 2), true},
      {"quantiser", "hnsw_ef_construction", "0", UL_SET(quantiser.hnsw_ef_construction, 0), false},
      {"quantiser", "hnsw_ef_construction", "1", UL_SET(quantiser.hnsw_ef_construction, 1), true},
      {"quantiser", "hnsw_ef_search", "0", UL_SET(quantiser.hnsw_ef_search, 0), false},
      {"quantiser", "hnsw_ef_search", "1", UL_SET(quantiser.hnsw_ef_search, 1), true},
      {"quantiser", "ivf_nlist", "-1", UL_SET(quantiser.ivf_nlist, -1), false},
      {"quantiser", "ivf_nlist", "0", UL_SET(quantiser.ivf_nlist, 0), true},
      {"quantiser", "ivf_nprobe", "0", UL_SET(quantiser.ivf_nprobe, 0), false},
      {"quantiser", "ivf_nprobe", "1", UL_SET(quantiser.ivf_nprobe, 1), true},
      {"quantiser", "seeded_neighbours", "0", UL_SET(quantiser.seeded_neighbours, 0), false},
      {"quantiser", "seeded_neighbours", "1", UL_SET(quantiser.seeded_neighbours, 1), true},
      {"chow_liu", "smoothing", "0", UL_SET(chow_liu.smoothing, 0.0), false},
      {"chow_liu", "smoothing", "-1", UL_SET(chow_liu.smoothing, -1.0), false},
      {"chow_liu", "smoothing", "1e-9", UL_SET(chow_liu.smoothing, 1e-9), true},
      {"classifier", "bailout_epsilon", "0", UL_SET(classifier.bailout.epsilon, 0.0), false},
      {"classifier", "bailout_epsilon", "1e-12", UL_SET(classifier.bailout.epsilon, 1e-12), true},
      {"classifier", "bailout_epsilon", "0.999", UL_SET(classifier.bailout.epsilon, 0.999), true},
      {"classifier", "bailout_epsilon", "1", UL_SET(classifier.bailout.epsilon, 1.0), false},
      {"sensor", "true_positive", "0", UL_SET(sensor.true_positive, 0.0f), false},
      {"sensor", "true_positive", "1e-3", UL_SET(sensor.true_positive, 1e-3f), true},
      {"sensor", "true_positive", "1", UL_SET(sensor.true_positive, 1.0f), true},
      {"sensor", "true_positive", "1.01", UL_SET(sensor.true_positive, 1.01f), false},
      {"sensor", "false_positive", "-0.01", UL_SET(sensor.false_positive, -0.01f), false},
      {"sensor", "false_positive", "0", UL_SET(sensor.false_positive, 0.0f), true},
      {"sensor", "false_positive", "0.34", UL_SET(sensor.false_positive, 0.34f), true},
      {"sensor", "false_positive", "0.35", UL_SET(sensor.false_positive, 0.35f), false},  // = true_positive
      {"exemplars", "min_purity", "0", UL_SET(min_purity, 0.0), false},
      {"exemplars", "min_purity", "1e-3", UL_SET(min_purity, 1e-3), true},
      {"exemplars", "min_purity", "1", UL_SET(min_purity, 1.0), true},
      {"exemplars", "min_purity", "1.01", UL_SET(min_purity, 1.01), false},
  };
  return settings;
}

std::string Document(const Setting& s) {
  return std::string("{\"") + s.section + "\": {\"" + s.key + "\": " + s.json_value + "}}";
}

// The section's own check on `c`, and the stage that uses the section run on empty input (each
// stage checks its config before its input).
std::optional<frontend::ConfigProblem> Validate(const std::string& section, const LearnConfig& c) {
  if (section == "superpixels") return frontend::ValidateSuperpixelConfig(c.frontend.superpixels);
  if (section == "planes") return frontend::ValidatePlaneConfig(c.frontend.planes);
  if (section == "patches") return frontend::ValidatePatchConfig(c.frontend.patches);
  if (section == "vocabulary") return ValidateLeaderFollowerConfig(c.vocabulary);
  if (section == "quantiser") return ValidateQuantiserConfig(c.quantiser);
  if (section == "chow_liu") return ValidateChowLiuConfig(c.chow_liu);
  if (section == "sensor") return ValidateSensorConfig(c.sensor);
  if (section == "exemplars") return ValidateExemplarConfig(c.min_purity);
  EXPECT_EQ(section, "classifier");
  return ValidateClassifierConfig(c.classifier);
}
Status RunStage(const std::string& section, const LearnConfig& c) {
  if (section == "superpixels") {
    return frontend::ComputeSuperpixels(cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)), c.frontend.superpixels).status();
  }
  if (section == "planes") return frontend::SegmentPlanes({}, c.frontend.planes).status();
  if (section == "patches") return frontend::BuildPatches(frontend::Superpixels(), {}, {}, {}, c.frontend.patches).status();
  if (section == "vocabulary") {
    // Both leader-follower variants have the same contract.
    const Status ref = LeaderFollowerRef(nullptr, 0, 0, c.vocabulary).status();
    const Status batched = LeaderFollower(nullptr, 0, 0, c.vocabulary).status();
    EXPECT_EQ(ref.code(), batched.code());
    return batched;
  }
  if (section == "quantiser") return Quantiser::Build(Vocabulary(), c.quantiser).status();
  if (section == "chow_liu") return LearnChowLiuTree(Observations(), c.chow_liu).status();
  if (section == "sensor" || section == "exemplars") return Train({}, SyntheticClassMap(2), c).status();
  return ExemplarClassifier::Create(kernels::ExemplarModel(), {}, c.classifier).status();
}

TEST(ConfigRangesTest, OutOfRangeIsRefusedByParserCheckAndStage) {
  for (const Setting& s : Settings()) {
    if (s.in_range) continue;
    const std::string doc = Document(s);
    SCOPED_TRACE(doc);
    const std::string qualified = std::string(s.section) + "." + s.key;
    const auto parsed = ParseLearnConfig(doc);
    ASSERT_FALSE(parsed.ok());
    EXPECT_EQ(parsed.status().code(), ErrorCode::kInvalidArgument);
    LearnConfig c;
    s.set(&c);
    const auto problem = Validate(s.section, c);
    ASSERT_TRUE(problem.has_value());
    EXPECT_EQ(problem->field, s.key);
    // The parser names the key and words the check's own expectation.
    EXPECT_NE(parsed.status().message().find("'" + qualified + "' must be " + problem->expected), std::string::npos)
        << parsed.status().message();
    const Status stage = RunStage(s.section, c);
    EXPECT_EQ(stage.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(stage.message().find(std::string(s.key) + " = "), std::string::npos) << stage.message();
    EXPECT_NE(stage.message().find("expected " + problem->expected), std::string::npos) << stage.message();
    // Train checks every section before any work, so none reaches a model file.
    const Status train = Train({}, SyntheticClassMap(2), c).status();
    EXPECT_EQ(train.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(train.message().find(std::string(s.key) + " = "), std::string::npos) << train.message();
  }
}

TEST(ConfigRangesTest, RangeEdgesAndDefaultsAreAccepted) {
  for (const Setting& s : Settings()) {
    if (!s.in_range) continue;
    const std::string doc = Document(s);
    SCOPED_TRACE(doc);
    const auto parsed = ParseLearnConfig(doc);
    EXPECT_TRUE(parsed.ok()) << parsed.status().message();
    LearnConfig c;
    s.set(&c);
    EXPECT_FALSE(Validate(s.section, c).has_value());
  }
  const LearnConfig defaults;
  for (const char* section :
       {"superpixels", "planes", "patches", "vocabulary", "quantiser", "chow_liu", "classifier", "sensor",
        "exemplars"}) {
    EXPECT_FALSE(Validate(section, defaults).has_value()) << section;
  }
}

// A number beyond a double's range is malformed JSON to the parser (nlohmann throws
// out_of_range 406, not a parse_error), never an infinite setting.
TEST(ConfigRangesTest, NumberOverflowIsMalformedJson) {
  for (const char* doc : {R"({"chow_liu": {"smoothing": 1e400}})", R"({"vocabulary": {"tau": -1e400}})"}) {
    SCOPED_TRACE(doc);
    const auto parsed = ParseLearnConfig(doc);
    ASSERT_FALSE(parsed.ok());
    EXPECT_EQ(parsed.status().code(), ErrorCode::kCorruptData);
    EXPECT_NE(parsed.status().message().find("1e400"), std::string::npos) << parsed.status().message();
  }
}

// Infinite tau or smoothing (which a JSON number reaches only by overflowing: tau, a float, past
// 3.4e38) is refused by the check and the stage alike, as are NaN (no JSON number) and the
// bail-out settings the JSON does not expose.
TEST(ConfigRangesTest, SettingsOutsideTheJsonAreRefusedByCheckAndStage) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const std::vector<Setting> settings = {
      {"vocabulary", "tau", "", UL_SET(vocabulary.tau, static_cast<float>(kInf)), false},
      {"chow_liu", "smoothing", "", UL_SET(chow_liu.smoothing, kInf), false},
      {"classifier", "margin_nats", "", UL_SET(classifier.bailout.margin_nats, -0.5), false},
      {"classifier", "posterior_tolerance", "", UL_SET(classifier.bailout.posterior_tolerance, -1e-3), false},
      {"classifier", "bailout_epsilon", "", UL_SET(classifier.bailout.epsilon, std::nan("")), false},
      {"classifier", "margin_nats", "", UL_SET(classifier.bailout.margin_nats, std::nan("")), false},
      {"classifier", "posterior_tolerance", "", UL_SET(classifier.bailout.posterior_tolerance, std::nan("")), false},
      {"sensor", "true_positive", "", UL_SET(sensor.true_positive, std::nanf("")), false},
      {"sensor", "false_positive", "", UL_SET(sensor.false_positive, std::nanf("")), false},
      {"exemplars", "min_purity", "", UL_SET(min_purity, std::nan("")), false},
  };
  for (const Setting& s : settings) {
    SCOPED_TRACE(s.key);
    LearnConfig c;
    s.set(&c);
    const auto problem = Validate(s.section, c);
    ASSERT_TRUE(problem.has_value());
    EXPECT_EQ(problem->field, s.key);
    const Status stage = RunStage(s.section, c);
    EXPECT_EQ(stage.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(stage.message().find(std::string(s.key) + " = "), std::string::npos) << stage.message();
  }
}

#undef UL_SET

}  // namespace
}  // namespace ul::learn

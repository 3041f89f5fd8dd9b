// The front-end settings' ranges are one check (frontend::Validate...Config) shared by each stage
// and the learn config parser: every value just outside a range is refused by all three (the
// parser naming "section.key", the stage naming "key ="), and every value on a range's edge is
// accepted by the parser and the check.
#include <gtest/gtest.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "engine/frontend/frontend.h"
#include "engine/learn/config.h"

namespace ul::learn {
namespace {

using frontend::FrontendConfig;

struct Setting {
  const char* section;  ///< "superpixels", "planes" or "patches"
  const char* key;
  const char* json_value;
  std::function<void(FrontendConfig*)> set;  ///< the same value in the struct
  bool in_range;  ///< on the range's edge (accepted), else just outside it (refused)
};

#define UL_SET(field, value) [](FrontendConfig* c) { c->field = value; }

const std::vector<Setting>& Settings() {
  static const std::vector<Setting> settings = {
      {"superpixels", "sigma", "-0.5", UL_SET(superpixels.sigma, -0.5), false},
      {"superpixels", "sigma", "0", UL_SET(superpixels.sigma, 0.0), true},
      {"superpixels", "sigma", "100", UL_SET(superpixels.sigma, 100.0), true},
      {"superpixels", "sigma", "100.5", UL_SET(superpixels.sigma, 100.5), false},
      {"superpixels", "k", "0", UL_SET(superpixels.k, 0.0f), false},
      {"superpixels", "k", "-3", UL_SET(superpixels.k, -3.0f), false},
      {"superpixels", "min_size", "-1", UL_SET(superpixels.min_size, -1), false},
      {"superpixels", "min_size", "0", UL_SET(superpixels.min_size, 0), true},
      {"superpixels", "weight_drop_bits", "-1", UL_SET(superpixels.weight_drop_bits, -1), false},
      {"superpixels", "weight_drop_bits", "0", UL_SET(superpixels.weight_drop_bits, 0), true},
      {"superpixels", "weight_drop_bits", "23", UL_SET(superpixels.weight_drop_bits, 23), true},
      {"superpixels", "weight_drop_bits", "24", UL_SET(superpixels.weight_drop_bits, 24), false},
      {"planes", "cell_size_m", "0", UL_SET(planes.cell_size_m, 0.0f), false},
      {"planes", "min_cell_points", "2", UL_SET(planes.min_cell_points, 2), false},
      {"planes", "min_cell_points", "3", UL_SET(planes.min_cell_points, 3), true},
      {"planes", "max_iterations", "0", UL_SET(planes.max_iterations, 0), false},
      {"planes", "max_iterations", "1", UL_SET(planes.max_iterations, 1), true},
      {"planes", "max_scoring_points", "2", UL_SET(planes.max_scoring_points, 2), false},
      {"planes", "max_scoring_points", "3", UL_SET(planes.max_scoring_points, 3), true},
      {"planes", "max_scoring_points", "256", UL_SET(planes.max_scoring_points, 256), true},
      {"planes", "max_scoring_points", "257", UL_SET(planes.max_scoring_points, 257), false},
      {"planes", "noise_sigma_m", "0", UL_SET(planes.noise_sigma_m, 0.0f), false},
      {"planes", "min_inlier_fraction", "0", UL_SET(planes.min_inlier_fraction, 0.0f), false},
      {"planes", "min_inlier_fraction", "1", UL_SET(planes.min_inlier_fraction, 1.0f), true},
      {"planes", "min_inlier_fraction", "1.01", UL_SET(planes.min_inlier_fraction, 1.01f), false},
      {"planes", "max_rms_m", "0", UL_SET(planes.max_rms_m, 0.0f), false},
      {"planes", "merge_angle_deg", "-1", UL_SET(planes.merge_angle_deg, -1.0f), false},
      {"planes", "merge_angle_deg", "0", UL_SET(planes.merge_angle_deg, 0.0f), true},
      {"planes", "merge_angle_deg", "90", UL_SET(planes.merge_angle_deg, 90.0f), true},
      {"planes", "merge_angle_deg", "90.5", UL_SET(planes.merge_angle_deg, 90.5f), false},
      {"planes", "merge_offset_m", "-0.01", UL_SET(planes.merge_offset_m, -0.01f), false},
      {"planes", "merge_offset_m", "0", UL_SET(planes.merge_offset_m, 0.0f), true},
      {"patches", "min_points", "0", UL_SET(patches.min_points, 0), false},
      {"patches", "min_points", "1", UL_SET(patches.min_points, 1), true},
  };
  return settings;
}

#undef UL_SET

std::string Document(const Setting& s) {
  return std::string("{\"") + s.section + "\": {\"" + s.key + "\": " + s.json_value + "}}";
}

// The section's own check on `c`, and the stage that uses the section run on empty input.
std::optional<frontend::ConfigProblem> Validate(const std::string& section, const FrontendConfig& c) {
  if (section == "superpixels") return frontend::ValidateSuperpixelConfig(c.superpixels);
  if (section == "planes") return frontend::ValidatePlaneConfig(c.planes);
  return frontend::ValidatePatchConfig(c.patches);
}
Status RunStage(const std::string& section, const FrontendConfig& c) {
  if (section == "superpixels") {
    return frontend::ComputeSuperpixels(cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)), c.superpixels).status();
  }
  if (section == "planes") return frontend::SegmentPlanes({}, c.planes).status();
  return frontend::BuildPatches(frontend::Superpixels(), {}, {}, {}, c.patches).status();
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
    FrontendConfig c;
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
  }
}

TEST(ConfigRangesTest, RangeEdgesAndDefaultsAreAccepted) {
  for (const Setting& s : Settings()) {
    if (!s.in_range) continue;
    const std::string doc = Document(s);
    SCOPED_TRACE(doc);
    const auto parsed = ParseLearnConfig(doc);
    EXPECT_TRUE(parsed.ok()) << parsed.status().message();
    FrontendConfig c;
    s.set(&c);
    EXPECT_FALSE(Validate(s.section, c).has_value());
  }
  const FrontendConfig defaults;
  EXPECT_FALSE(frontend::ValidateSuperpixelConfig(defaults.superpixels).has_value());
  EXPECT_FALSE(frontend::ValidatePlaneConfig(defaults.planes).has_value());
  EXPECT_FALSE(frontend::ValidatePatchConfig(defaults.patches).has_value());
}


}  // namespace
}  // namespace ul::learn

// Tests engine/frontend/config_problem (first failed check, its message) and the front-end
// checks on values a config file cannot hold (NaN, infinity) and on several bad fields at once.
// The ranges themselves, against the config parser and the stages: tests/engine/learn/config_ranges_test.cc.
#include "engine/frontend/config_problem.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "engine/frontend/patches.h"
#include "engine/frontend/planes.h"
#include "engine/frontend/superpixels.h"

namespace ul::frontend {
namespace {

TEST(ConfigProblemTest, KeepsTheFirstFailedCheck) {
  FirstConfigProblem problem;
  problem.Check(true, "a", 1, ">= 0");
  EXPECT_FALSE(problem.problem().has_value());
  problem.Check(false, "b", -2, ">= 0");
  problem.Check(false, "c", -3, ">= 0");
  ASSERT_TRUE(problem.problem().has_value());
  EXPECT_EQ(problem.problem()->field, "b");
  EXPECT_EQ(problem.problem()->value, "-2");
  EXPECT_EQ(problem.problem()->expected, ">= 0");
}

TEST(ConfigProblemTest, StatusNamesThePlaceFieldValueAndRange) {
  EXPECT_TRUE(ConfigProblemStatus("Stage", std::nullopt).ok());
  const Status s = ConfigProblemStatus("Stage", ConfigProblem{"min_size", "-1", ">= 0"});
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "Stage: min_size = -1; expected >= 0");
}

TEST(ConfigProblemTest, NonFiniteValuesAreOutOfRange) {
  const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf("");
  SuperpixelConfig sp;
  sp.k = inf;
  EXPECT_EQ(ValidateSuperpixelConfig(sp)->field, "k");
  sp = SuperpixelConfig();
  sp.sigma = std::nan("");
  EXPECT_EQ(ValidateSuperpixelConfig(sp)->field, "sigma");
  for (float PlaneConfig::*field : {&PlaneConfig::cell_size_m, &PlaneConfig::noise_sigma_m,
                                    &PlaneConfig::min_inlier_fraction, &PlaneConfig::max_rms_m,
                                    &PlaneConfig::merge_angle_deg, &PlaneConfig::merge_offset_m}) {
    PlaneConfig pl;
    pl.*field = nan;
    EXPECT_TRUE(ValidatePlaneConfig(pl).has_value());
  }
  PlaneConfig pl;
  pl.cell_size_m = inf;
  EXPECT_EQ(ValidatePlaneConfig(pl)->field, "cell_size_m");
}

TEST(ConfigProblemTest, ReportsTheFirstBadFieldInFieldOrder) {
  SuperpixelConfig sp;
  sp.weight_drop_bits = 30;
  sp.min_size = -1;
  EXPECT_EQ(ValidateSuperpixelConfig(sp)->field, "min_size");
  PlaneConfig pl;
  pl.merge_offset_m = -1.0f;
  pl.max_iterations = 0;
  EXPECT_EQ(ValidatePlaneConfig(pl)->field, "max_iterations");
  PatchConfig pa;
  pa.min_points = -4;
  const auto problem = ValidatePatchConfig(pa);
  ASSERT_TRUE(problem.has_value());
  EXPECT_EQ(problem->value, "-4");
}

}  // namespace
}  // namespace ul::frontend

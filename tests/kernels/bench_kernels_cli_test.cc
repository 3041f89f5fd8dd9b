// Tests `urbanlabel bench kernels` end to end on a small random model: exit codes, the JSON
// table (one object per kernel with the documented fields) and that the reference agrees with
// itself; bad options give a clear message and the documented exit code.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "kernels/likelihood_evaluator.h"
#include "tests/testing/shared_data.h"

namespace {

struct CliRun {
  int exit_code;
  std::string output;
};

CliRun RunCli(const std::string& args) {
  const std::string cmd = std::string(UL_CLI_PATH) + " " + args + " 2>&1";
  CliRun r{-1, ""};
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[512];
  while (fgets(buf, sizeof buf, pipe) != nullptr) r.output += buf;
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(BenchKernelsCliTest, RandomModelWritesTheJsonTable) {
  const auto dir = ul::testing::MakeTempDir("bench_kernels");
  const auto json_path = dir / "kernels.json";
  const CliRun r = RunCli("bench kernels --random --words 300 --exemplars 40 --patches 6 "
                       "--min-seconds 0 --simd-target scalar --json " + json_path.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("simd_bailout"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("SCALAR"), std::string::npos) << r.output;
  // Each speed target of the issue on a line of its own, with its verdict.
  EXPECT_NE(r.output.find("targets, this run (SCALAR):"), std::string::npos) << r.output;
  for (const char* target : {"simd_full >= 10x scalar_full", "simd_bailout >= 8x scalar_bailout",
                             "scalar_bailout >= 20x scalar_full", "simd_bailout >= 20x simd_full",
                             "sparse_exact >= 10x simd_bailout"}) {
    const size_t at = r.output.find(std::string("  ") + target);
    ASSERT_NE(at, std::string::npos) << target << "\n" << r.output;
    const std::string line = r.output.substr(at, r.output.find('\n', at) - at);
    EXPECT_TRUE(line.find("x  met") != std::string::npos || line.find("x  MISSED") != std::string::npos) << line;
  }
  std::ifstream in(json_path);
  const auto json = nlohmann::json::parse(in);
  ASSERT_EQ(json.size(), 5u);
  for (auto k : ul::kernels::AllLikelihoodKernels()) {
    const auto& o = json.at(ul::kernels::LikelihoodKernelName(k));
    for (const char* field : {"patches_per_s", "speedup", "terms_evaluated", "top_class_agreement",
                              "max_posterior_diff", "simd_target"}) {
      EXPECT_TRUE(o.contains(field)) << field;
    }
    EXPECT_EQ(o.at("simd_target"), "SCALAR");
    EXPECT_GT(o.at("patches_per_s").get<double>(), 0.0);
  }
  EXPECT_EQ(json["scalar_full"]["top_class_agreement"].get<double>(), 1.0);
  EXPECT_EQ(json["scalar_full"]["max_posterior_diff"].get<double>(), 0.0);
  EXPECT_EQ(json["simd_full"]["terms_evaluated"].get<double>(), 1.0);
  EXPECT_LE(json["sparse_exact"]["max_posterior_diff"].get<double>(), 1e-6);
}

TEST(BenchKernelsCliTest, BadOptionsFailClearly) {
  CliRun r = RunCli("bench kernels --random --patches 2 --words 50 --exemplars 5 --simd-target neon");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--simd-target 'neon' is not available"), std::string::npos) << r.output;
  r = RunCli("bench kernels");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--random"), std::string::npos) << r.output;
  r = RunCli("bench kernels --model /nonexistent/model.ulm --data /tmp --sequences 00");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("/nonexistent/model.ulm"), std::string::npos) << r.output;
  r = RunCli("bench kernels --random --model /nonexistent/model.ulm");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("either --random or --model"), std::string::npos) << r.output;
  r = RunCli("bench kernels --random --patches 0");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

// Settings CLI11's range checks let through (NaN passes them) or that only the learn side's
// checks (ValidateClassifierConfig, ValidateSensorConfig) know: each exits 1 naming the option and
// what it must be, where the kernels' UL_CHECK used to abort (exit 134).
TEST(BenchKernelsCliTest, OutOfRangeSettingsAreRefusedNamingTheOption) {
  const struct {
    const char* args;
    const char* message;
  } cases[] = {
      {"--epsilon nan", "--epsilon = nan; expected in (0, 1)"},
      {"--epsilon 0", "--epsilon = 0.000000; expected in (0, 1)"},
      {"--epsilon 1", "--epsilon = 1.000000; expected in (0, 1)"},
      {"--margin nan", "--margin = nan; expected >= 0"},
      {"--margin -1", "--margin = -1.000000; expected >= 0"},
      {"--posterior-tolerance nan", "--posterior-tolerance = nan; expected >= 0"},
      {"--posterior-tolerance -0.5", "--posterior-tolerance = -0.500000; expected >= 0"},
      {"--false-positive nan", "--false-positive = nan; expected in [0, true_positive)"},
      {"--false-positive -0.1", "--false-positive = -0.100000; expected in [0, true_positive)"},
      {"--false-positive 0.35", "--false-positive = 0.350000; expected in [0, true_positive)"},
      {"--min-seconds nan", "--min-seconds = nan; expected in [0, 600]"},
      {"--min-seconds 601", "--min-seconds = 601.000000; expected in [0, 600]"},
      {"--min-seconds -1", "--min-seconds = -1.000000; expected in [0, 600]"},
      {"--exemplars 200000 --words 6000",
       "--words 6000 x --exemplars 200000 is 1200000000 exemplar-word levels; expected at most 2^30"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    // The checks come before anything else; were one to let its value through, the unavailable
    // --simd-target (checked next, as in BadOptionsFailClearly) would stop the run at once.
    const CliRun r = RunCli(std::string("bench kernels --random --patches 2 --simd-target neon ") + c.args);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find(std::string("urbanlabel: bench kernels: ") + c.message), std::string::npos) << r.output;
  }
  // The bail-out settings are checked for a trained model too (before it is loaded).
  const CliRun r = RunCli("bench kernels --model /nonexistent/model.ulm --simd-target neon --epsilon nan");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--epsilon = nan"), std::string::npos) << r.output;
}

}  // namespace

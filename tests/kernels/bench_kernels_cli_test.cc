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
  r = RunCli("bench kernels --model /nonexistent/model.bin --data /tmp --sequences 00");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("engine/learn"), std::string::npos) << r.output;
  r = RunCli("bench kernels --random --patches 0");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

}  // namespace

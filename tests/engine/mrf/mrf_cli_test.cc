// tests/engine/mrf/mrf_cli_test.cc
// `urbanlabel mrf solve`: output on a small UAI model (energy equal to the brute-force optimum
// on a tree), exit 1 with the line number on a malformed file, exit 2 on a bad option.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

#include "engine/mrf/brute_force.h"
#include "engine/mrf/random_model.h"
#include "engine/mrf/uai.h"
#include "tests/testing/shared_data.h"

namespace ul::mrf {
namespace {

struct CliRun {
  int code;
  std::string out;
};
CliRun RunCli(const std::string& args) {
  const std::string cmd = std::string(UL_CLI_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  CliRun r{-1, ""};
  if (p == nullptr) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(MrfCli, SolvesAUaiFile) {
  const auto dir = testing::MakeTempDir("mrfcli");
  const PairwiseModel model = MakeRandomModel({.num_nodes = 7, .num_labels = 3, .tree = true, .seed = 9});
  ASSERT_TRUE(WriteUai(model, dir / "t.uai").ok());
  const double best = SolveBruteForce(model)->energy;
  for (const std::string solver : {"trws", "bp", "icm"}) {
    const CliRun r = RunCli("mrf solve " + (dir / "t.uai").string() + " --solver " + solver +
                         " --iterations 30");
    ASSERT_EQ(r.code, 0) << r.out;
    const size_t at = r.out.find("energy: ");
    ASSERT_NE(at, std::string::npos) << r.out;
    const double energy = std::stod(r.out.substr(at + 8));
    if (solver != "icm") {
      EXPECT_NEAR(energy, best, 1e-4) << r.out;
    }
    EXPECT_NE(r.out.find("bound: "), std::string::npos);
    EXPECT_NE(r.out.find("labels: "), std::string::npos);
  }
  std::FILE* f = std::fopen((dir / "bad.uai").c_str(), "w");
  std::fputs("MARKOV\n2\n2 2\n1\n2 0 1\n4\n1 1 x 1\n", f);
  std::fclose(f);
  const CliRun bad = RunCli("mrf solve " + (dir / "bad.uai").string());
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.out.find("bad.uai:7:"), std::string::npos) << bad.out;
  EXPECT_EQ(RunCli("mrf solve " + (dir / "t.uai").string() + " --solver magic").code, 2);
  EXPECT_EQ(RunCli("mrf solve").code, 2);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ul::mrf

// Tests the `urbanlabel synth` CLI (apps/cmd_synth.cc): a small run succeeds and writes the KITTI
// layout plus the preview, which `urbanlabel info` reads; corrupt options exit 1 (runtime) or 2 (usage) with a message naming
// the fault.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tests/testing/shared_data.h"

namespace {
namespace fs = std::filesystem;

struct CliRun {
  int exit_code;
  std::string output;
};

CliRun RunCli(const std::string& args, const fs::path& dir, const std::string& command = "synth") {
  const fs::path log = dir / "cli.log";
  const std::string cmd = std::string(UL_CLI_PATH) + " " + command + " " + args + " > '" + log.string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, ss.str()};
}

TEST(CmdSynthTest, SmallRunWritesLayoutAndPreview) {
  const fs::path dir = ul::testing::MakeTempDir("cmd_synth");
  const CliRun r = RunCli("--out '" + (dir / "out").string() + "' --frames 2 --width 64 --height 32 --beams 8 "
                       "--azimuth-step 1 --threads 1 --preview '" + (dir / "sheet.png").string() + "'", dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"calib.txt", "poses.txt", "times.txt", "image_2/000001.png", "image_2_labels/000001.png",
                        "velodyne/000001.bin", "labels/000001.label"}) {
    EXPECT_TRUE(fs::exists(dir / "out/sequences/00" / f)) << f;
  }
  EXPECT_TRUE(fs::exists(dir / "sheet.png"));
  EXPECT_NE(r.output.find("tarmac"), std::string::npos) << r.output;
  // The project's own reader summarises it without complaint.
  const CliRun info = RunCli("'" + (dir / "out").string() + "' --classmap paper7", dir, "info");
  EXPECT_EQ(info.exit_code, 0) << info.output;
  EXPECT_NE(info.output.find("0 bad frames"), std::string::npos) << info.output;
  fs::remove_all(dir);
}

TEST(CmdSynthTest, CorruptOptionsGiveClearErrors) {
  const fs::path dir = ul::testing::MakeTempDir("cmd_synth_bad");
  const std::string out = "--out '" + (dir / "out").string() + "' ";
  CliRun r = RunCli(out + "--frames 0", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--frames = 0"), std::string::npos) << r.output;
  r = RunCli(out + "--width 100000 --height 5", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--width = 100000"), std::string::npos) << r.output;
  r = RunCli(out + "--frames many", dir);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  std::ofstream(dir / "plain_file") << "x";
  r = RunCli("--out '" + (dir / "plain_file" / "sub").string() + "' --frames 1", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("cannot create output folder"), std::string::npos) << r.output;
  r = RunCli("--frames 1", dir);  // --out missing
  EXPECT_EQ(r.exit_code, 2) << r.output;
  fs::remove_all(dir);
}

}  // namespace

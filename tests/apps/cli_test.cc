// Tests the `urbanlabel` CLI as a user runs it (UL_CLI_PATH): --help on every subcommand exits 0,
// usage errors exit 2, runtime failures exit 1 with "urbanlabel: <message>"; and `info` on the
// real data and on a fabricated dataset with a bad frame (listed, the rest summarised, exit 1).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "engine/io/atomic_file.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::app {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

struct CliRun {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliRun RunCli(const std::vector<std::string>& args) {
  std::string cmd = ShellQuote(UL_CLI_PATH);
  for (const auto& a : args) cmd += " " + ShellQuote(a);
  cmd += " 2>&1";
  CliRun run;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return run;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) run.output.append(buf, n);
  const int status = ::pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return run;
}

using ::ul::testing::Contains;

// Names listed under "Subcommands:" in CLI11's help text.
std::vector<std::string> Subcommands(const std::string& help) {
  std::vector<std::string> names;
  std::istringstream in(help);
  std::string line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("Subcommands:", 0) == 0) {
      in_section = true;
      continue;
    }
    if (!in_section) continue;
    if (line.empty() || line[0] != ' ') break;
    std::istringstream words(line);
    std::string name;
    if (words >> name) names.push_back(name);
  }
  return names;
}

TEST(CliTest, HelpOnEverySubcommandExitsZero) {
  const CliRun top = RunCli({"--help"});
  ASSERT_EQ(top.exit_code, 0) << top.output;
  std::vector<std::vector<std::string>> pending;
  for (const auto& name : Subcommands(top.output)) pending.push_back({name});
  std::set<std::string> seen;
  while (!pending.empty()) {
    std::vector<std::string> path = pending.back();
    pending.pop_back();
    std::vector<std::string> args = path;
    args.push_back("--help");
    const CliRun run = RunCli(args);
    std::string joined;
    for (const auto& p : path) joined += (joined.empty() ? "" : " ") + p;
    seen.insert(joined);
    EXPECT_EQ(run.exit_code, 0) << joined << ":\n" << run.output;
    EXPECT_TRUE(Contains(run.output, "Usage:")) << joined;
    for (const auto& child : Subcommands(run.output)) {
      auto deeper = path;
      deeper.push_back(child);
      pending.push_back(deeper);
    }
  }
  EXPECT_TRUE(seen.count("info")) << "info is not listed in --help";
}

TEST(CliTest, UsageErrorsExitTwo) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"info", "/tmp", "--no-such-option"},
        std::vector<std::string>{"info"},  // root is required
        std::vector<std::string>{"no-such-command"}, std::vector<std::string>{},
        std::vector<std::string>{"info", "/tmp", "--threads", "-3"}}) {
    const CliRun run = RunCli(args);
    std::string joined;
    for (const auto& a : args) joined += " " + a;
    EXPECT_EQ(run.exit_code, 2) << joined << ":\n" << run.output;
  }
}

TEST(CliTest, RuntimeFailuresExitOneWithPrefixedMessage) {
  const fs::path dir = ul::testing::MakeTempDir("cli_fail");
  const CliRun missing = RunCli({"info", (dir / "nope").string()});
  EXPECT_EQ(missing.exit_code, 1) << missing.output;
  EXPECT_TRUE(Contains(missing.output, "urbanlabel: dataset root '" + (dir / "nope").string() +
                                           "' does not exist"))
      << missing.output;
  const CliRun no_sequences = RunCli({"info", dir.string()});
  EXPECT_EQ(no_sequences.exit_code, 1);
  EXPECT_TRUE(Contains(no_sequences.output, "urbanlabel: ")) << no_sequences.output;
  EXPECT_TRUE(Contains(no_sequences.output, "sequences/")) << no_sequences.output;

  ul::testing::WriteFakeSequence(dir, "00", 1);
  const CliRun bad_map = RunCli({"info", dir.string(), "--classmap", "no_such_map"});
  EXPECT_EQ(bad_map.exit_code, 1);
  EXPECT_TRUE(Contains(bad_map.output, "urbanlabel: class map 'no_such_map' not found"))
      << bad_map.output;
  const CliRun bad_seq = RunCli({"info", dir.string(), "--sequences", "00,05"});
  EXPECT_EQ(bad_seq.exit_code, 1);
  EXPECT_TRUE(Contains(bad_seq.output, "urbanlabel: sequence '05' not found")) << bad_seq.output;
  fs::remove_all(dir);
}

TEST(CliTest, InfoReportsBadFrameAndCarriesOn) {
  const fs::path dir = ul::testing::MakeTempDir("cli_bad_frame");
  const fs::path seq00 = ul::testing::WriteFakeSequence(dir, "00", 3);
  ul::testing::WriteFakeSequence(dir, "02", 2);
  const fs::path bad_label = seq00 / "labels" / "000001.label";
  ul::testing::WriteLabelsRaw(bad_label, std::vector<uint32_t>(7, 40));
  // A second sequence that cannot be opened at all is reported too.
  const fs::path seq03 = ul::testing::WriteFakeSequence(dir, "03", 1);
  fs::remove(seq03 / "poses.txt");
  const fs::path json_path = dir / "out" / "info.json";
  const CliRun run = RunCli({"info", dir.string(), "--json", json_path.string(), "--threads", "2"});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "BAD FRAME 00/000001")) << run.output;
  EXPECT_TRUE(Contains(run.output, bad_label.string())) << run.output;
  EXPECT_TRUE(Contains(run.output, "BAD SEQUENCE")) << run.output;
  EXPECT_TRUE(Contains(run.output, "sequence 02: 2 frames (2 read, 0 bad)")) << run.output;
  EXPECT_TRUE(Contains(run.output, "urbanlabel: 1 bad frame and 1 bad sequence in")) << run.output;
  // Everything is printed before the failure: the summary line precedes the error.
  EXPECT_LT(run.output.find("5 frames, 1 bad frames"), run.output.find("urbanlabel: 1 bad frame"));

  auto text = io::ReadFile(json_path);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  const json doc = json::parse(*text);
  EXPECT_EQ(doc["bad_frames"], 1);
  ASSERT_EQ(doc["sequences"].size(), 2u);
  const json& s00 = doc["sequences"][0];
  EXPECT_EQ(s00["name"], "00");
  EXPECT_EQ(s00["frames"], 3);
  EXPECT_EQ(s00["frames_ok"], 2);
  EXPECT_EQ(s00["bad_frames"][0]["frame"], "000001");
  EXPECT_TRUE(Contains(s00["bad_frames"][0]["error"].get<std::string>(), bad_label.string()));
  EXPECT_EQ(s00["in_view_points"], 2 * ul::testing::kFakeInView);
  EXPECT_EQ(doc["bad_sequences"][0]["name"], "03");
  EXPECT_TRUE(Contains(doc["bad_sequences"][0]["error"].get<std::string>(), "poses.txt"));
  fs::remove_all(dir);
}

TEST(CliTest, InfoOnRealDataWritesJson) {
  UL_REQUIRE_KITTI_MINI(root);
  const fs::path dir = ul::testing::MakeTempDir("cli_real");
  const fs::path json_path = dir / "info.json";
  const CliRun run =
      RunCli({"info", root.string(), "--sequences", "00,02", "--json", json_path.string()});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "sequence 00: 10 frames")) << run.output;
  EXPECT_TRUE(Contains(run.output, "1241 x 376")) << run.output;
  auto text = io::ReadFile(json_path);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  const json doc = json::parse(*text);
  EXPECT_EQ(doc["frames"], 20);
  EXPECT_EQ(doc["bad_frames"], 0);
  EXPECT_EQ(doc["class_map"]["name"], "semantickitti");
  ASSERT_EQ(doc["sequences"].size(), 2u);
  for (const json& s : doc["sequences"]) {
    SCOPED_TRACE(s["name"].get<std::string>());
    EXPECT_EQ(s["frames_ok"], 10);
    EXPECT_EQ(s["image"]["width"], 1241);
    EXPECT_GT(s["in_view_fraction"].get<double>(), 0.10);
    EXPECT_LT(s["in_view_fraction"].get<double>(), 0.25);
    EXPECT_EQ(s["checks"]["in_view_fraction"]["pass"], true);
    EXPECT_EQ(s["checks"]["road_lower_half"]["pass"], true);
    EXPECT_EQ(s["labels"]["classes"].size(), 5u);
    EXPECT_LE(s["points_per_scan"]["min"].get<double>(), s["points_per_scan"]["median"].get<double>());
  }
  fs::remove_all(dir);
}

// The demo's path through the CLI on a tiny synthetic city: synth, train, label, eval succeed; a
// truncated scan makes `label` exit 3 with the frame in failures.json while the rest is labelled;
// an out-of-range option is a runtime error (exit 1) naming it.
TEST(CliTest, SynthTrainLabelEvalAndPartialFailure) {
  const fs::path dir = ul::testing::MakeTempDir("cli_pipeline");
  const std::string city = (dir / "city").string(), model = (dir / "m.ulm").string();
  CliRun run = RunCli({"synth", "--out", city, "--sequences", "2", "--frames", "4", "--width", "480",
                       "--height", "144", "--beams", "32", "--azimuth-step", "0.35"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  // The default class map (semantickitti) claims none of the city's paper7 ids: refused before
  // the front end, with the map that fits named.
  run = RunCli({"train", "--data", city, "--sequences", "00", "--out", model, "--quiet"});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "class map 'semantickitti' claims none of the")) << run.output;
  EXPECT_TRUE(Contains(run.output, "class map 'paper7' claims 100% of them: pass --classmap paper7")) << run.output;
  EXPECT_FALSE(fs::exists(model));
  run = RunCli({"info", city, "--sequences", "00"});  // info says the same, and goes on
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "class map check    class map 'semantickitti' claims none")) << run.output;
  run = RunCli({"info", city, "--sequences", "00", "--classmap", "paper7"});
  EXPECT_FALSE(Contains(run.output, "class map check")) << run.output;
  run = RunCli({"train", "--data", city, "--sequences", "00", "--classmap", "paper7", "--out", model,
                "--quiet"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "exemplars per class")) << run.output;

  // The other drive's labelled patches added to the model (its class map by default).
  const std::string extended = (dir / "extended.ulm").string();
  run = RunCli({"train", "--data", city, "--sequences", "01", "--extend", model, "--out", extended, "--quiet"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "m.ulm extended by 4 frames")) << run.output;
  EXPECT_TRUE(Contains(run.output, "exemplars added: grass=+")) << run.output;
  EXPECT_TRUE(fs::exists(extended));
  run = RunCli({"train", "--data", city, "--sequences", "01", "--extend", model, "--out", extended, "--config",
                (dir / "c.json").string()});
  EXPECT_EQ(run.exit_code, 2) << run.output;
  run = RunCli({"train", "--data", city, "--sequences", "01", "--extend", model, "--out",
                (dir / "x.ulm").string(), "--classmap", "semantickitti", "--quiet"});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "is not the model's ('paper7'")) << run.output;
  EXPECT_FALSE(fs::exists(dir / "x.ulm"));
  // What the extended model holds: its classes' priors, patches and exemplars; the MRF weights.
  run = RunCli({"info", "--model", extended, "--json", (dir / "model.json").string()});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "format 3")) << run.output;
  EXPECT_TRUE(Contains(run.output, "class map paper7")) << run.output;
  EXPECT_TRUE(Contains(run.output, "label uses its defaults")) << run.output;
  const json model_info = json::parse(*io::ReadFile(dir / "model.json"));
  EXPECT_TRUE(model_info["extendable"].get<bool>());
  size_t listed = 0;
  for (const auto& c : model_info["classes"]) listed += c["exemplars"].get<size_t>();
  EXPECT_EQ(listed, model_info["exemplars"].get<size_t>());
  EXPECT_EQ(RunCli({"info"}).exit_code, 2);

  const fs::path bad_scan = dir / "city" / "sequences" / "01" / "velodyne" / "000001.bin";
  fs::resize_file(bad_scan, fs::file_size(bad_scan) - 3);
  const fs::path out = dir / "out";
  run = RunCli({"label", "--model", model, "--data", city, "--sequences", "01", "--out", out.string(),
                "--progress", "off"});
  EXPECT_EQ(run.exit_code, 3) << run.output;
  EXPECT_TRUE(Contains(run.output, "000001.bin")) << run.output;
  EXPECT_TRUE(Contains(run.output, "3 frames labelled")) << run.output;
  auto failures = io::ReadFile(out / "failures.json");
  ASSERT_TRUE(failures.ok()) << failures.status().ToString();
  EXPECT_TRUE(Contains(*failures, "000001")) << *failures;
  EXPECT_TRUE(fs::exists(out / "sequences" / "01" / "labels" / "000002.label"));
  // labelling.json names the model file by its own header checksum (bytes 20-27), and the kernel
  // that ran; a --kernel override changes the settings, not the model's checksum.
  const std::string model_file = *io::ReadFile(model);
  char header_checksum[17];
  uint64_t checksum = 0;
  std::memcpy(&checksum, model_file.data() + 20, 8);
  std::snprintf(header_checksum, sizeof(header_checksum), "%016llx", static_cast<unsigned long long>(checksum));
  const json record = json::parse(*io::ReadFile(out / "sequences" / "01" / "labelling.json"));
  EXPECT_EQ(record["model"]["checksum"], header_checksum);
  run = RunCli({"info", "--model", model, "--json", (dir / "m.json").string()});  // the same checksum
  EXPECT_TRUE(Contains(run.output, std::string("checksum ") + header_checksum)) << run.output;
  EXPECT_EQ(json::parse(*io::ReadFile(dir / "m.json"))["checksum"], header_checksum);
  EXPECT_EQ(record["model"]["path"], model);
  EXPECT_EQ(record["settings"]["kernel"], "sparse_exact");
  run = RunCli({"info", "--pred", out.string(), "--data", city, "--json", (dir / "pred.json").string()});
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "sequence 01: 3 of 4 frames done, 1 failed in the last run")) << run.output;
  EXPECT_TRUE(Contains(run.output, "made by model " + model)) << run.output;
  EXPECT_EQ(json::parse(*io::ReadFile(dir / "pred.json"))["sequences"][0]["done"], 3);
  const fs::path kernel_out = dir / "out_bailout";
  run = RunCli({"label", "--model", model, "--data", city, "--sequences", "01", "--out", kernel_out.string(),
                "--kernel", "simd_bailout", "--progress", "off"});
  EXPECT_EQ(run.exit_code, 3) << run.output;
  const json kernel_record = json::parse(*io::ReadFile(kernel_out / "sequences" / "01" / "labelling.json"));
  EXPECT_EQ(kernel_record["model"]["checksum"], header_checksum);
  EXPECT_EQ(kernel_record["settings"]["kernel"], "simd_bailout");
  EXPECT_NE(kernel_record["run_key"], record["run_key"]);

  run = RunCli({"eval", "--pred", out.string(), "--data", city, "--sequences", "01", "--classmap",
                "paper7", "--json", (dir / "eval.json").string()});
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "Spatio-Temporal")) << run.output;
  EXPECT_TRUE(Contains(run.output, "predictions of 01: model " + model)) << run.output;
  const auto report = nlohmann::json::parse(*io::ReadFile(dir / "eval.json"));
  EXPECT_EQ(report["labellings"]["01"]["class_map"], "paper7");
  // Without --classmap, eval scores against the predictions' class map (their labelling.json);
  // another class map is refused, since it would read their output ids as its own classes.
  run = RunCli({"eval", "--pred", out.string(), "--data", city, "--sequences", "01"});
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "eval: class map 'paper7', the predictions'")) << run.output;
  run = RunCli({"eval", "--pred", out.string(), "--data", city, "--sequences", "01", "--classmap", "semantickitti"});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "the predictions were made with class map 'paper7'")) << run.output;

  run = RunCli({"label", "--model", model, "--data", city, "--out", out.string(), "--window", "0"});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "urbanlabel: label: --window")) << run.output;
  run = RunCli({"label", "--model", model, "--data", city, "--out", out.string(), "--no-such-flag"});
  EXPECT_EQ(run.exit_code, 2) << run.output;
  run = RunCli({"label", "--model", model, "--data", city, "--out", out.string(), "--mode", "sideways"});
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "--mode")) << run.output;

  // Batch mode (centred windows) over the same partly broken sequence.
  const fs::path batch_out = dir / "batch";
  run = RunCli({"label", "--model", model, "--data", city, "--sequences", "01", "--out",
                batch_out.string(), "--mode", "batch", "--progress", "off"});
  EXPECT_EQ(run.exit_code, 3) << run.output;
  EXPECT_TRUE(Contains(run.output, "3 frames labelled")) << run.output;
  EXPECT_TRUE(fs::exists(batch_out / "sequences" / "01" / "labels" / "000000.label"));

  // A min purity that would score no patch is refused before tune trains its folds.
  run = RunCli({"tune", "--model", model, "--data", city, "--sequences", "00", "--min-purity", "nan", "--out",
                (dir / "w.json").string()});
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "urbanlabel: tune: min purity nan is outside [0, 1]")) << run.output;
  EXPECT_FALSE(fs::exists(dir / "w.json"));
  // A small grid with one held-out frame scored per block (the centre run of each 2-frame block),
  // its progress and what the weights file says was scored.
  run = RunCli({"tune", "--model", model, "--data", city, "--sequences", "00", "--folds", "2", "--terms", "potts",
                "--patch-weights", "uniform", "--scored-per-block", "1", "--out", (dir / "w.json").string()});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "[tune]   scoring 00/000000..000000 (--scored-per-block)")) << run.output;
  EXPECT_TRUE(Contains(run.output, "[tune] grid 35/35 candidates")) << run.output;
  const json tuned = json::parse(*io::ReadFile(dir / "w.json"));
  EXPECT_EQ(tuned["tuning"]["scored"], json({"00/000000..000000", "00/000002..000002"})) << tuned.dump();
  EXPECT_EQ(tuned["tuning"]["held_out"], json({"00/000000..000001", "00/000002..000003"})) << tuned.dump();
  EXPECT_EQ(tuned["tuning"]["candidates"], 35);

  // `bench pipeline` on the intact sequence: an untimed warm-up, then both thread counts once a
  // round for three rounds, and the SPEC's two end-to-end targets against the medians, each with
  // its verdict.
  run = RunCli({"bench", "pipeline", "--model", model, "--data", city, "--sequences", "00", "--json",
                (dir / "pipeline.json").string()});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "warm-up (untimed), threads 2: 4 scenes")) << run.output;
  EXPECT_TRUE(Contains(run.output, "round 3, threads 2: 4 scenes")) << run.output;
  EXPECT_FALSE(Contains(run.output, "round 4,")) << run.output;
  EXPECT_TRUE(Contains(run.output, "2 threads / 1 thread:")) << run.output;
  EXPECT_TRUE(Contains(run.output, "(median; rounds ")) << run.output;
  EXPECT_TRUE(Contains(run.output, "targets, this run (medians of 3 round(s)):")) << run.output;
  for (const char* target : {"one scene <= 100 ms on one thread", "2 threads >= 1.8x one thread"}) {
    const size_t at = run.output.find(target);
    ASSERT_NE(at, std::string::npos) << target << "\n" << run.output;
    const std::string line = run.output.substr(at, run.output.find('\n', at) - at);
    EXPECT_TRUE(Contains(line, "  met") || Contains(line, "  MISSED")) << line;
  }
  auto pipeline_json = io::ReadFile(dir / "pipeline.json");
  ASSERT_TRUE(pipeline_json.ok()) << pipeline_json.status().ToString();
  EXPECT_TRUE(Contains(*pipeline_json, "speedup_2_over_1")) << *pipeline_json;
  // The CPU time per scene beside the wall clock, for each thread count.
  const json pipeline = json::parse(*pipeline_json);
  for (const char* threads : {"1", "2"}) {
    ASSERT_TRUE(pipeline["cpu_ms_per_scene"].contains(threads)) << *pipeline_json;
    EXPECT_GT(pipeline["cpu_ms_per_scene"][threads].get<double>(), 0.0);
  }
  EXPECT_TRUE(Contains(run.output, "ms per scene, all threads)")) << run.output;
  // Every round's figures beside the medians, which lie within them.
  ASSERT_EQ(pipeline["per_round"]["1"].size(), 3u) << *pipeline_json;
  ASSERT_EQ(pipeline["per_round_speedup_2_over_1"].size(), 3u) << *pipeline_json;
  std::vector<double> one_thread;
  for (const auto& r : pipeline["per_round"]["1"]) one_thread.push_back(r["scenes_per_s"].get<double>());
  std::sort(one_thread.begin(), one_thread.end());
  EXPECT_EQ(pipeline["scenes_per_s"]["1"].get<double>(), one_thread[1]) << *pipeline_json;
  EXPECT_EQ(pipeline["warmup"], true);
  // One round without the warm-up; no rounds is refused.
  run = RunCli({"bench", "pipeline", "--model", model, "--data", city, "--sequences", "00", "--threads", "1",
                "--rounds", "1", "--no-warmup"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_FALSE(Contains(run.output, "warm-up")) << run.output;
  EXPECT_TRUE(Contains(run.output, "round 1, threads 1: 4 scenes")) << run.output;
  EXPECT_FALSE(Contains(run.output, "threads 2")) << run.output;
  run = RunCli({"bench", "pipeline", "--model", model, "--data", city, "--rounds", "0"});
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "--rounds")) << run.output;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::app

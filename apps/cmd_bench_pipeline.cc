// apps/cmd_bench_pipeline.cc
// `urbanlabel bench pipeline`: end-to-end scenes per second of `label` on 1 and 2 threads (and
// any others asked for), with the per-stage breakdown laid out like Table 4 of the paper. Beside
// the wall clock it gives the process's CPU time per scene, which other jobs on a shared host
// barely move (the wall-clock figures of one binary swing up to 1.5x there). After an untimed
// warm-up run, each thread count is timed once a round, in turn, and every figure and verdict is
// the median over the rounds.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <time.h>
#include <unistd.h>

#include "apps/bench_stats.h"
#include "apps/command_registry.h"
#include "engine/eval/output_layout.h"
#include "engine/io/atomic_file.h"
#include "engine/label/labeller.h"
#include "simd/targets.h"

namespace ul::app {
namespace {
namespace fs = std::filesystem;

// CPU seconds of every thread of this process so far.
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct BenchArgs {
  std::string model, data, json, kernel;
  std::vector<std::string> sequences;
  std::vector<int> threads = {1, 2};
  int rounds = 3;
  bool warmup = true;
};

// One timed `label` run over the whole selection at `threads` threads.
struct TimedRun {
  double scenes_per_s = 0, cpu_ms_per_scene = 0, seconds = 0;
  size_t scenes = 0;
  std::vector<eval::StageTimingRow> stages;
};

TimedRun LabelOnce(const label::Labeller& labeller, const BenchArgs& a, int threads, const fs::path& scratch) {
  fs::remove_all(scratch);
  label::LabelRunOptions run;
  if (!a.sequences.empty()) run.sequences = a.sequences;
  run.batch.out_dir = scratch;
  run.batch.threads = threads;
  run.batch.progress = pipeline::ProgressMode::kOff;
  const double cpu_start = ProcessCpuSeconds();
  const auto summary = ValueOrThrow(label::LabelDataset(labeller, a.data, run));
  const double cpu_seconds = ProcessCpuSeconds() - cpu_start;
  if (!summary.all_ok()) {
    throw CommandError{std::to_string(summary.failed) + " frame(s) failed, first: " +
                       summary.failures.front().message};
  }
  TimedRun r;
  r.scenes = summary.processed;
  r.seconds = summary.seconds;
  r.scenes_per_s = double(summary.processed) / summary.seconds;
  r.cpu_ms_per_scene = 1000.0 * cpu_seconds / double(summary.processed);
  if (auto times = eval::ReadTimings(eval::TimingsPath(scratch)); times.ok()) r.stages = eval::SummariseTimings(*times);
  fs::remove_all(scratch);
  return r;
}

void PrintRun(const char* what, int threads, const TimedRun& r) {
  std::printf("%sthreads %d: %zu scenes in %.2f s = %.2f scenes/s (%.1f ms per scene; CPU %.1f ms per scene, all "
              "threads)\n",
              what, threads, r.scenes, r.seconds, r.scenes_per_s, 1000.0 / r.scenes_per_s, r.cpu_ms_per_scene);
}

int RunBenchPipeline(const BenchArgs& a) {
  label::LabelConfig config;
  config.kernel = a.kernel;
  const auto labeller =
      ValueOrThrow(label::Labeller::Create(ValueOrThrow(learn::LoadModel(a.model)), config));
  const fs::path scratch =
      fs::temp_directory_path() / ("urbanlabel_bench_pipeline_" + std::to_string(::getpid()));
  // Each thread count once, in the order given (the first is the baseline).
  std::vector<int> counts;
  for (int t : a.threads) {
    if (std::find(counts.begin(), counts.end(), t) == counts.end()) counts.push_back(t);
  }

  // Warm the page cache so the first thread count is not charged for cold reads.
  {
    const auto dataset = ValueOrThrow(io::Dataset::Open(
        a.data, a.sequences.empty() ? std::optional<std::vector<std::string>>{} : a.sequences));
    for (const auto& seq : dataset.sequences())
      for (size_t i = 0; i < seq.size(); ++i) (void)seq.LoadFrame(i);
  }
  // And the process: a first run pays for its threads' scratch buffers (fresh pages), the heap's
  // growth and TBB's workers, which a long bulk run pays once (the first of eight one-thread runs
  // on KITTI took 128 ms a scene, the other seven 103-105).
  if (a.warmup) {
    const int most = *std::max_element(counts.begin(), counts.end());
    PrintRun("warm-up (untimed), ", most, LabelOnce(*labeller, a, most, scratch));
  }

  // Rounds: every thread count once a round, in turn, so that all of them sample the same
  // stretch of a shared host's load; each figure is the median over the rounds, and the ratio
  // the median of the rounds' own ratios (both halves of each measured side by side).
  std::map<int, std::vector<TimedRun>> runs;
  for (int r = 0; r < a.rounds; ++r) {
    for (int t : counts) {
      runs[t].push_back(LabelOnce(*labeller, a, t, scratch));
      PrintRun(("round " + std::to_string(r + 1) + ", ").c_str(), t, runs[t].back());
    }
  }
  const auto median_of = [&](int t, double TimedRun::*field) {
    std::vector<double> v;
    for (const TimedRun& run : runs[t]) v.push_back(run.*field);
    return Median(v);
  };

  nlohmann::json out;
  out["simd_target"] = simd::DispatchedTargetName();
  out["kernel"] = kernels::LikelihoodKernelName(labeller->model().config.classifier.kernel);
  if (!a.kernel.empty()) out["kernel"] = a.kernel;
  out["rounds"] = a.rounds;
  out["warmup"] = a.warmup;
  std::map<int, double> rate, cpu_ms_per_scene;
  std::printf("\nmedians of %d round(s):\n", a.rounds);
  for (int t : counts) {
    rate[t] = median_of(t, &TimedRun::scenes_per_s);
    cpu_ms_per_scene[t] = median_of(t, &TimedRun::cpu_ms_per_scene);
    const std::string key = std::to_string(t);
    out["scenes_per_s"][key] = rate[t];
    out["cpu_ms_per_scene"][key] = cpu_ms_per_scene[t];
    for (const TimedRun& run : runs[t]) {
      out["per_round"][key].push_back({{"scenes_per_s", run.scenes_per_s}, {"cpu_ms_per_scene", run.cpu_ms_per_scene}});
    }
    std::printf("threads %d: %.2f scenes/s (%.1f ms per scene; CPU %.1f ms per scene, all threads)\n", t, rate[t],
                1000.0 / rate[t], cpu_ms_per_scene[t]);
  }
  double ratio = 0;
  const bool both = rate.count(1) && rate.count(2);
  if (both) {
    std::vector<double> ratios;
    std::string listed;
    for (int r = 0; r < a.rounds; ++r) {
      ratios.push_back(runs[2][r].scenes_per_s / runs[1][r].scenes_per_s);
      char buf[32];
      std::snprintf(buf, sizeof(buf), "%s%.2fx", r ? ", " : "", ratios.back());
      listed += buf;
      out["per_round_speedup_2_over_1"].push_back(ratios.back());
    }
    ratio = Median(ratios);
    std::printf("2 threads / 1 thread: %.2fx (median; rounds %s)\n", ratio, listed.c_str());
    out["speedup_2_over_1"] = ratio;
  }
  // The stage table of the baseline's median round (the lower middle one for an even count).
  std::vector<const TimedRun*> by_rate;
  for (const TimedRun& run : runs[counts.front()]) by_rate.push_back(&run);
  std::sort(by_rate.begin(), by_rate.end(),
            [](const TimedRun* x, const TimedRun* y) { return x->scenes_per_s < y->scenes_per_s; });
  const std::vector<eval::StageTimingRow>& stages = by_rate[(by_rate.size() - 1) / 2]->stages;
  std::printf("\nPer stage at %d thread(s), its median round (Table 4 layout):\n%s", counts.front(),
              eval::FormatTimingTable(stages).c_str());
  for (const auto& row : stages) {
    out["stage_ms"][row.stage] = {{"mean", row.mean_ms}, {"max", row.max_ms}};
  }
  std::printf("SIMD target: %s\n", simd::DispatchedTargetName().c_str());
  // The end-to-end targets (SPEC section 7) against the medians; the figures are rounded
  // against the target (time up, ratio down) so that a shown figure never passes one it missed.
  if (rate.count(1)) {
    const double ms = 1000.0 / rate[1];
    std::printf("targets, this run (medians of %d round(s)):\n  %-36s %8.1f ms  %s\n", a.rounds,
                "one scene <= 100 ms on one thread", std::ceil(ms * 10) / 10, ms <= 100.0 ? "met" : "MISSED");
    // One thread's wall clock well above its CPU time: the core was not ours the whole run.
    if (ms > 1.2 * cpu_ms_per_scene[1]) {
      std::printf("  (wall clock %.1fx the CPU time of %.1f ms a scene: other jobs shared the cores, so these\n"
                  "   wall-clock verdicts say little; rerun on an idle machine)\n",
                  ms / cpu_ms_per_scene[1], cpu_ms_per_scene[1]);
    }
  }
  if (both) {
    std::printf("  %-36s %8.2fx    %s\n", "2 threads >= 1.8x one thread", std::floor(ratio * 100) / 100,
                ratio >= 1.8 ? "met" : "MISSED");
  }
  if (!a.json.empty()) {
    if (Status s = io::WriteFileAtomic(a.json, out.dump(2) + "\n"); !s.ok())
      throw CommandError{s.message()};
  }
  return 0;
}

const CommandRegistrar kBenchPipeline{
    "bench pipeline", "End-to-end scenes per second on 1 and 2 threads, per-stage breakdown",
    [](CLI::App* sub) {
      auto a = std::make_shared<BenchArgs>();
      sub->add_option("--model", a->model, "Model file from `urbanlabel train`")->required();
      sub->add_option("--data", a->data, "KITTI-layout root")->required();
      sub->add_option("--sequences", a->sequences, "Sequences (default: all)")->delimiter(',');
      sub->add_option("--threads", a->threads, "Thread counts to time, first one is the baseline")
          ->delimiter(',')
          ->capture_default_str();
      sub->add_option("--rounds", a->rounds,
                      "Timed runs of each thread count, taken in turn; figures are their medians")
          ->check(CLI::Range(1, 1000))
          ->capture_default_str();
      sub->add_flag("--warmup,!--no-warmup", a->warmup,
                    "An untimed first run, which pays for the threads' buffers and the heap's growth (default on)");
      sub->add_option("--kernel", a->kernel, "Likelihood kernel override");
      sub->add_option("--json", a->json,
                      "Write scenes_per_s, cpu_ms_per_scene (medians), per_round, speedup_2_over_1 and stage_ms here");
      return std::function<int()>([a] { return RunBenchPipeline(*a); });
    }};

}  // namespace
}  // namespace ul::app

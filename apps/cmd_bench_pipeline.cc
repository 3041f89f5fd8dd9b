// apps/cmd_bench_pipeline.cc
// `urbanlabel bench pipeline`: end-to-end scenes per second of `label` on 1 and 2 threads (and
// any others asked for), with the per-stage breakdown laid out like Table 4 of the paper. Beside
// the wall clock it gives the process's CPU time per scene, which other jobs on a shared host
// barely move (the wall-clock figures of one binary swing up to 1.5x there).
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <time.h>
#include <unistd.h>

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
};

int RunBenchPipeline(const BenchArgs& a) {
  label::LabelConfig config;
  config.kernel = a.kernel;
  const auto labeller =
      ValueOrThrow(label::Labeller::Create(ValueOrThrow(learn::LoadModel(a.model)), config));
  const fs::path scratch =
      fs::temp_directory_path() / ("urbanlabel_bench_pipeline_" + std::to_string(::getpid()));

  // Warm the page cache so the first thread count is not charged for cold reads.
  {
    const auto dataset = ValueOrThrow(io::Dataset::Open(
        a.data, a.sequences.empty() ? std::optional<std::vector<std::string>>{} : a.sequences));
    for (const auto& seq : dataset.sequences())
      for (size_t i = 0; i < seq.size(); ++i) (void)seq.LoadFrame(i);
  }

  nlohmann::json out;
  out["simd_target"] = simd::DispatchedTargetName();
  out["kernel"] = kernels::LikelihoodKernelName(labeller->model().config.classifier.kernel);
  if (!a.kernel.empty()) out["kernel"] = a.kernel;
  std::map<int, double> rate, cpu_ms_per_scene;
  std::vector<eval::StageTimingRow> one_thread_rows;
  for (int t : a.threads) {
    fs::remove_all(scratch);
    label::LabelRunOptions run;
    if (!a.sequences.empty()) run.sequences = a.sequences;
    run.batch.out_dir = scratch;
    run.batch.threads = t;
    run.batch.progress = pipeline::ProgressMode::kOff;
    const double cpu_start = ProcessCpuSeconds();
    const auto summary = ValueOrThrow(label::LabelDataset(*labeller, a.data, run));
    const double cpu_seconds = ProcessCpuSeconds() - cpu_start;
    if (!summary.all_ok()) {
      throw CommandError{std::to_string(summary.failed) + " frame(s) failed, first: " +
                         summary.failures.front().message};
    }
    rate[t] = double(summary.processed) / summary.seconds;
    out["scenes_per_s"][std::to_string(t)] = rate[t];
    const double cpu_ms = 1000.0 * cpu_seconds / double(summary.processed);
    cpu_ms_per_scene[t] = cpu_ms;
    out["cpu_ms_per_scene"][std::to_string(t)] = cpu_ms;
    std::printf("threads %d: %zu scenes in %.2f s = %.2f scenes/s (%.1f ms per scene; CPU %.1f ms per scene, all "
                "threads)\n",
                t, summary.processed, summary.seconds, rate[t], 1000.0 / rate[t], cpu_ms);
    auto times = eval::ReadTimings(eval::TimingsPath(scratch));
    if (times.ok() && t == a.threads.front()) one_thread_rows = eval::SummariseTimings(*times);
  }
  fs::remove_all(scratch);
  if (rate.count(1) && rate.count(2)) {
    std::printf("2 threads / 1 thread: %.2fx\n", rate[2] / rate[1]);
    out["speedup_2_over_1"] = rate[2] / rate[1];
  }
  std::printf("\nPer stage at %d thread(s) (Table 4 layout):\n%s", a.threads.front(),
              eval::FormatTimingTable(one_thread_rows).c_str());
  for (const auto& row : one_thread_rows) {
    out["stage_ms"][row.stage] = {{"mean", row.mean_ms}, {"max", row.max_ms}};
  }
  std::printf("SIMD target: %s\n", simd::DispatchedTargetName().c_str());
  // The end-to-end targets (SPEC section 7) against this run's rates; the figures are rounded
  // against the target (time up, ratio down) so that a shown figure never passes one it missed.
  if (rate.count(1)) {
    const double ms = 1000.0 / rate[1];
    std::printf("targets, this run:\n  %-36s %8.1f ms  %s\n", "one scene <= 100 ms on one thread",
                std::ceil(ms * 10) / 10, ms <= 100.0 ? "met" : "MISSED");
    // One thread's wall clock well above its CPU time: the core was not ours the whole run.
    if (ms > 1.2 * cpu_ms_per_scene[1]) {
      std::printf("  (wall clock %.1fx the CPU time of %.1f ms a scene: other jobs shared the cores, so these\n"
                  "   wall-clock verdicts say little; rerun on an idle machine)\n",
                  ms / cpu_ms_per_scene[1], cpu_ms_per_scene[1]);
    }
  }
  if (rate.count(1) && rate.count(2)) {
    const double ratio = rate[2] / rate[1];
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
      sub->add_option("--kernel", a->kernel, "Likelihood kernel override");
      sub->add_option("--json", a->json, "Write scenes_per_s, cpu_ms_per_scene and stage_ms here");
      return std::function<int()>([a] { return RunBenchPipeline(*a); });
    }};

}  // namespace
}  // namespace ul::app

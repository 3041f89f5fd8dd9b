// bench/batch_runner_bench.cc
// Throughput of the bulk runner (engine/pipeline/batch_runner.h) alone: frames per second when
// each frame writes KITTI-sized outputs (a 120k-point .label file, a 20k-member patch record
// file, the done marker; all fsynced), with no compute and with 20 ms of CPU work per frame,
// on 1 and 2 compute threads and 1, 2 or 4 writer threads. Shows what the write stage costs the 100
// ms/scene budget.
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>

#include "bench/bench_context.h"
#include "engine/pipeline/batch_runner.h"

namespace {

namespace fs = std::filesystem;
using ul::pipeline::FrameJob;
using ul::pipeline::FrameOutputs;

std::vector<FrameJob> Jobs(int n) {
  std::vector<FrameJob> jobs;
  for (int i = 0; i < n; ++i) {
    char frame[16];
    std::snprintf(frame, sizeof(frame), "%06d", i);
    jobs.push_back({"00", frame, static_cast<size_t>(i), "", false});
  }
  return jobs;
}

// Spins for `ms` of CPU time so threads compete for cores as real stages would.
uint64_t Spin(double ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double, std::milli>(ms);
  uint64_t x = 1;
  while (std::chrono::steady_clock::now() < end) {
    for (int i = 0; i < 1000; ++i) x = x * 6364136223846793005ull + 1442695040888963407ull;
  }
  return x;
}

// One run of the runner over `jobs` into a fresh `out`; false (and the benchmark skipped) when it
// fails.
bool RunOnce(benchmark::State& state, const std::vector<FrameJob>& jobs, const fs::path& out,
             int threads, int io_threads,
             std::function<ul::Result<FrameOutputs>(const FrameJob&)> per_frame) {
  ul::pipeline::BatchOptions options;
  options.out_dir = out;
  options.threads = threads;
  options.io_threads = io_threads;
  options.progress = ul::pipeline::ProgressMode::kOff;
  auto summary = ul::pipeline::RunBatch(jobs, std::move(per_frame), options);
  if (summary.ok() && summary->all_ok()) return true;
  state.SkipWithError("runner failed");
  return false;
}

void BM_BatchRunner(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const double compute_ms = static_cast<double>(state.range(1));
  const int io_threads = static_cast<int>(state.range(2));
  const int frames = 24;
  const fs::path out =
      fs::temp_directory_path() / ("ul_bench_runner_" + std::to_string(::getpid()));
  const auto jobs = Jobs(frames);
  for (auto _ : state) {
    state.PauseTiming();
    fs::remove_all(out);
    state.ResumeTiming();
    const bool ok =
        RunOnce(state, jobs, out, threads, io_threads,
                [compute_ms](const FrameJob& job) -> ul::Result<FrameOutputs> {
                  const uint64_t noise = compute_ms > 0 ? Spin(compute_ms) : 0;
                  FrameOutputs o;
                  o.files.push_back({fs::path("sequences/00/labels") / (job.frame + ".label"),
                                     std::string(120000 * 4, static_cast<char>(noise & 1))});
                  o.files.push_back({fs::path("sequences/00/patches") / (job.frame + ".patches"),
                                     std::string(20000 * 4 + 600 * 56, 'p')});
                  return o;
                });
    if (!ok) break;
  }
  fs::remove_all(out);
  state.SetItemsProcessed(state.iterations() * frames);
}

BENCHMARK(BM_BatchRunner)
    ->ArgNames({"threads", "compute_ms", "io_threads"})
    ->Args({1, 0, 1})
    ->Args({1, 0, 2})
    ->Args({1, 0, 4})
    ->Args({1, 20, 2})
    ->Args({2, 20, 2})
    ->Args({1, 20, 4})
    ->Args({2, 20, 4})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Peak resident memory of the process after runs of 100 or 1,000 frames of KITTI-sized outputs:
// with frames in flight bounded by the tokens it must not grow with the number of frames. Run
// each size in its own process (ru_maxrss is a high-water mark), e.g.
//   ul_bench --benchmark_filter='BM_BatchRunnerPeakMemory/frames:1000'
void BM_BatchRunnerPeakMemory(benchmark::State& state) {
  const int frames = static_cast<int>(state.range(0));
  const fs::path out =
      fs::temp_directory_path() / ("ul_bench_runner_mem_" + std::to_string(::getpid()));
  const auto jobs = Jobs(frames);
  for (auto _ : state) {
    fs::remove_all(out);
    const bool ok = RunOnce(
        state, jobs, out, /*threads=*/2, /*io_threads=*/0,
        [](const FrameJob& job) -> ul::Result<FrameOutputs> {
          FrameOutputs o;
          o.files.push_back({fs::path("sequences/00/labels") / (job.frame + ".label"),
                             std::string(120000 * 4, static_cast<char>(job.frame_index & 0xFF))});
          return o;
        });
    if (!ok) break;
  }
  fs::remove_all(out);
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_rss_mb"] = static_cast<double>(usage.ru_maxrss) / 1024.0;  // KiB on Linux
  state.SetItemsProcessed(state.iterations() * frames);
}
BENCHMARK(BM_BatchRunnerPeakMemory)
    ->ArgNames({"frames"})
    ->Arg(100)
    ->Arg(1000)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

// bench/dataset_bench.cc
// Data layer (SPEC section 1): opening a KITTI-layout archive must be instant and flat in memory
// (only frame ids are listed; poses parsed once), and reading a real frame costs what its files
// cost. Sizes: 1,000 and 100,000 frames of empty .bin files (never read by Open). The PNG decoder
// is timed against cv::imdecode on the same bytes, interleaved, as a ratio within the run.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bench/bench_context.h"
#include "engine/io/atomic_file.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/io/dataset_summary.h"
#include "engine/io/png_decode.h"

namespace {
namespace fs = std::filesystem;

// A sequence folder with `frames` empty scans and a full poses.txt; built once per size.
fs::path SyntheticArchive(size_t frames) {
  // Removed at exit: 100,000 files must not stay behind in the temporary folder.
  static struct Built : std::map<size_t, fs::path> {
    ~Built() {
      std::error_code ec;
      for (const auto& [n, root] : *this) fs::remove_all(root, ec);
    }
  } built;
  if (auto it = built.find(frames); it != built.end()) return it->second;
  const fs::path root = fs::temp_directory_path() /
                        ("ul_bench_archive_" + std::to_string(frames) + "_" + std::to_string(::getpid()));
  const fs::path seq = root / "sequences" / "00";
  fs::create_directories(seq / "velodyne");
  std::string poses;
  poses.reserve(frames * 160);
  char id[32];
  for (size_t i = 0; i < frames; ++i) {
    std::snprintf(id, sizeof(id), "%06zu.bin", i);
    const int fd = ::open((seq / "velodyne" / id).c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) ::close(fd);
    poses += "1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 "
             "2.392370e-10 3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 " +
             std::to_string(0.8 * double(i)) + "\n";
  }
  (void)ul::io::WriteFileAtomic(seq / "poses.txt", poses);
  (void)ul::io::WriteFileAtomic(
      seq / "calib.txt",
      "P2: 718.856 0 607.1928 45.38225 0 718.856 185.2157 -0.1130887 0 0 1 0.003779761\n"
      "Tr: 0.0004276802 -0.9999672 -0.008084492 -0.0119846 -0.007210627 0.008081198 -0.9999413 "
      "-0.05403985 0.9999739 0.0004859486 -0.007206934 -0.2921969\n");
  built[frames] = root;
  return root;
}

void BM_DatasetOpen(benchmark::State& state) {
  const size_t frames = static_cast<size_t>(state.range(0));
  const fs::path root = SyntheticArchive(frames);
  for (auto _ : state) {
    auto dataset = ul::io::Dataset::Open(root);
    if (!dataset.ok() || dataset->num_frames() != frames) {
      state.SkipWithError(dataset.ok() ? "wrong frame count" : dataset.status().message().c_str());
      break;
    }
    benchmark::DoNotOptimize(dataset);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(frames));
  state.counters["frames"] = static_cast<double>(frames);
}
BENCHMARK(BM_DatasetOpen)->Arg(1000)->Arg(100000)->Unit(benchmark::kMillisecond)->MinTime(0.5);

// Real sequence 00 of ../shared/data/semantickitti-mini, or nullopt after SkipWithError.
std::optional<ul::io::Sequence> RealSequence00(benchmark::State& state) {
  std::vector<fs::path> roots = {"../shared/data/semantickitti-mini",
                                 "/work/shared/data/semantickitti-mini"};
  if (const char* env = std::getenv("UL_SHARED_DATA")) {
    roots.insert(roots.begin(), fs::path(env) / "semantickitti-mini");
  }
  for (const fs::path& root : roots) {
    if (!fs::is_directory(root / "sequences")) continue;
    auto seq = ul::io::Sequence::Open(root / "sequences" / "00");
    if (seq.ok()) return std::move(seq).value();
    state.SkipWithError(seq.status().message().c_str());
    return std::nullopt;
  }
  state.SkipWithError("../shared/data/semantickitti-mini not found");
  return std::nullopt;
}

// Reads the frames of real sequence 00 in turn (PNG decode, 2 MB scan, labels) and, with
// `project`, projects each into image_2.
void LoadRealFrames(benchmark::State& state, bool project) {
  const auto seq = RealSequence00(state);
  if (!seq) return;
  size_t i = 0;
  for (auto _ : state) {
    auto scene = seq->LoadFrame(i++ % seq->size());
    if (!scene.ok()) {
      state.SkipWithError(scene.status().message().c_str());
      break;
    }
    benchmark::DoNotOptimize(scene->image.data);
    if (project) {
      benchmark::DoNotOptimize(ul::io::ProjectToCamera(scene->calib, scene->points,
                                                       scene->image.cols, scene->image.rows));
    }
  }
  state.SetItemsProcessed(state.iterations());
}

// Reading one real frame and projecting it.
void BM_LoadRealFrame(benchmark::State& state) { LoadRealFrames(state, /*project=*/true); }
BENCHMARK(BM_LoadRealFrame)->Unit(benchmark::kMillisecond)->MinTime(0.5);

// The pipeline's "load" stage alone: Sequence::LoadFrame, no projection.
void BM_LoadRealFrameOnly(benchmark::State& state) { LoadRealFrames(state, /*project=*/false); }
BENCHMARK(BM_LoadRealFrameOnly)->Unit(benchmark::kMillisecond)->MinTime(0.5);

double ThreadCpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

// ul::io::DecodePng against cv::imdecode(IMREAD_COLOR) on the same in-memory bytes of the ten
// real sequence-00 images, alternating per iteration so both see the same machine load. Counters:
// thread CPU ms per image of each, and opencv_over_ours (the speed-up).
void BM_DecodeKittiPng(benchmark::State& state) {
  const auto seq = RealSequence00(state);
  if (!seq) return;
  std::vector<std::string> files;
  for (size_t f = 0; f < seq->size(); ++f) {
    auto bytes = ul::io::ReadFile(seq->dir() / "image_2" / (seq->frame_id(f) + ".png"));
    if (!bytes.ok()) {
      state.SkipWithError(bytes.status().message().c_str());
      return;
    }
    files.push_back(std::move(bytes).value());
  }
  double ours_ms = 0.0, opencv_ms = 0.0;
  size_t i = 0;
  for (auto _ : state) {
    const std::string& png = files[i++ % files.size()];
    const double t0 = ThreadCpuMs();
    cv::Mat ours;
    const ul::Status status = ul::io::DecodePng(png, &ours);
    const double t1 = ThreadCpuMs();
    const cv::Mat reference =
        cv::imdecode(cv::Mat(1, int(png.size()), CV_8UC1, const_cast<char*>(png.data())),
                     cv::IMREAD_COLOR);
    const double t2 = ThreadCpuMs();
    if (!status.ok() || reference.size() != ours.size()) {
      state.SkipWithError(status.ok() ? "size differs from cv::imdecode"
                                      : status.message().c_str());
      break;
    }
    ours_ms += t1 - t0;
    opencv_ms += t2 - t1;
  }
  const double n = double(std::max<int64_t>(1, state.iterations()));
  state.counters["ours_ms"] = ours_ms / n;
  state.counters["opencv_ms"] = opencv_ms / n;
  state.counters["opencv_over_ours"] = ours_ms > 0.0 ? opencv_ms / ours_ms : 0.0;
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DecodeKittiPng)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// `urbanlabel info` on sequence 00 with 1 and 2 threads (frames read in parallel by TBB).
void BM_SummarizeRealSequence(benchmark::State& state) {
  const auto seq = RealSequence00(state);
  if (!seq) return;
  auto map = ul::io::ClassMap::Load("semantickitti");
  if (!map.ok()) {
    state.SkipWithError(map.status().message().c_str());
    return;
  }
  ul::io::SummaryOptions options;
  options.max_threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    benchmark::DoNotOptimize(ul::io::SummarizeSequence(*seq, *map, options));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(seq->size()));
}
BENCHMARK(BM_SummarizeRealSequence)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

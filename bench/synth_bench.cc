// bench/synth_bench.cc
// Synthetic city frame cost on one core (issue 3 target: image + scan + labels <= 0.3 s at the
// default 1241x376, 64 beams), split into camera, lidar and file encoding.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "bench/bench_context.h"
#include "engine/synth/generator.h"

namespace {

using ul::synth::SynthOptions;
using ul::synth::SynthSequence;

// One default-size sequence, built once (city + BVH are per sequence, not per frame).
const SynthSequence* DefaultSequence() {
  static std::unique_ptr<SynthSequence> seq = [] {
    SynthOptions options;
    options.frames = 64;
    auto device = ul::synth::RayDevice::Create();
    auto s = SynthSequence::Create(options, 0, device.value());
    return s.ok() ? std::move(s).value() : nullptr;
  }();
  return seq.get();
}

void Context(benchmark::State& state) {
  state.SetLabel("1241x376, 64 beams, 0.17 deg");
  state.counters["threads"] = 1;
}

// Everything a frame needs except files: traffic scene, camera image + labels, lidar scan + labels.
void BM_SynthFrame(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const SynthSequence* seq = DefaultSequence();
  if (seq == nullptr) return state.SkipWithError("cannot build the synthetic sequence");
  int f = 0;
  size_t points = 0;
  for (auto _ : state) {
    auto frame = seq->Render(f++ % 64);
    if (!frame.ok()) return state.SkipWithError(frame.status().message().c_str());
    points += frame->scan.points.size();
    benchmark::DoNotOptimize(frame->image.bgr.data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["points_per_frame"] = static_cast<double>(points) / state.iterations();
  Context(state);
}
BENCHMARK(BM_SynthFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

// Times one sensor (camera or lidar) of frame 10, with its traffic scene built outside the loop.
template <typename Sensor>
void RunSensor(benchmark::State& state, const Sensor& sensor) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const SynthSequence* seq = DefaultSequence();
  if (seq == nullptr) return state.SkipWithError("cannot build the synthetic sequence");
  ul::synth::TriangleMesh mesh;
  ul::synth::RayScene traffic;
  auto view = seq->ViewAt(10, &mesh, &traffic);
  if (!view.ok()) return state.SkipWithError(view.status().message().c_str());
  const Eigen::Matrix4d T_world_body = ul::synth::WorldFromBody(seq->drive()[10]);
  for (auto _ : state) sensor(*seq, *view, T_world_body);
  state.SetItemsProcessed(state.iterations());
  Context(state);
}

void BM_SynthCamera(benchmark::State& state) {
  RunSensor(state, [](const SynthSequence& seq, const ul::synth::SceneView& view, const Eigen::Matrix4d& T) {
    auto image = ul::synth::RenderCamera(view, seq.rig().K, T * seq.rig().T_body_cam0, seq.LightingAt(10), 1);
    benchmark::DoNotOptimize(image.bgr.data);
  });
}
BENCHMARK(BM_SynthCamera)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SynthLidar(benchmark::State& state) {
  RunSensor(state, [](const SynthSequence& seq, const ul::synth::SceneView& view, const Eigen::Matrix4d& T) {
    auto scan = ul::synth::ScanLidar(view, seq.lidar(), T * seq.rig().T_body_lidar, 1);
    benchmark::DoNotOptimize(scan.points.data());
  });
}
BENCHMARK(BM_SynthLidar)->Unit(benchmark::kMillisecond)->UseRealTime();

// PNG encoding of the two images (what WriteSynthFrame adds on top of rendering).
void BM_SynthEncode(benchmark::State& state) {
  const SynthSequence* seq = DefaultSequence();
  if (seq == nullptr) return state.SkipWithError("cannot build the synthetic sequence");
  auto frame = seq->Render(10);
  if (!frame.ok()) return state.SkipWithError(frame.status().message().c_str());
  std::vector<uint8_t> bytes;
  for (auto _ : state) {
    cv::imencode(".png", frame->image.bgr, bytes);
    cv::imencode(".png", frame->image.labels, bytes);
    benchmark::DoNotOptimize(bytes.data());
  }
  state.SetItemsProcessed(state.iterations());
  Context(state);
}
BENCHMARK(BM_SynthEncode)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

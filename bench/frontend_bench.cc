// bench/frontend_bench.cc
// Front end stages (SPEC section 2, steps 1-4) on KITTI frame 00/000000: our FH segmentation
// beside OpenCV's GraphSegmentation (same sigma/k/min_size) and beside its own exact-float mode,
// the SIMD edge-weight kernel beside its scalar reference, planes, features.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <opencv2/ximgproc/segmentation.hpp>
#include <optional>
#include <vector>

#include "engine/frontend/frontend.h"
#include "engine/io/kitti.h"
#include "kernels/edge_weights.h"
#include "simd/targets.h"

namespace {

namespace fs = std::filesystem;
using ul::frontend::FrontendConfig;

struct Fixture {
  ul::io::Scene scene;
  ul::io::CameraView view;
  std::vector<Eigen::Vector3f> all_cam0;
  Eigen::Vector3f up;
};

const Fixture* GetFixture() {
  static const std::optional<Fixture> fixture = []() -> std::optional<Fixture> {
    std::vector<fs::path> roots;
    if (const char* env = std::getenv("UL_SHARED_DATA")) roots.emplace_back(fs::path(env) / "semantickitti-mini");
    roots.emplace_back(fs::path(UL_SOURCE_DIR) / ".." / "shared" / "data" / "semantickitti-mini");
    roots.emplace_back("/work/shared/data/semantickitti-mini");
    for (const auto& root : roots) {
      const auto seq = root / "sequences" / "00";
      auto calib = ul::io::LoadCalibration(seq / "calib.txt");
      if (!calib.ok()) continue;
      auto scene = ul::io::LoadScene(seq, "000000", 0, *calib, Eigen::Matrix4d::Identity());
      if (!scene.ok()) continue;
      Fixture f;
      f.scene = std::move(scene).value();
      f.view = ul::io::ProjectToCamera(f.scene.calib, f.scene.points, f.scene.image.cols, f.scene.image.rows);
      const Eigen::Matrix4f T = f.scene.calib.T_cam0_lidar.cast<float>();
      for (const auto& p : f.scene.points) f.all_cam0.push_back((T * Eigen::Vector4f(p.x, p.y, p.z, 1)).head<3>());
      f.up = ul::frontend::VerticalAxisCam0(f.scene.calib);
      return f;
    }
    return std::nullopt;
  }();
  return fixture ? &*fixture : nullptr;
}

#define UL_FIXTURE_OR_SKIP(state)                                              \
  const Fixture* fx = GetFixture();                                            \
  if (fx == nullptr) {                                                         \
    state.SkipWithError("KITTI mini frame 00/000000 not found (../shared/data)"); \
    return;                                                                    \
  }                                                                            \
  state.counters["pixels"] = static_cast<double>(fx->scene.image.total());    \
  state.SetLabel(ul::simd::DispatchedTargetName())

void BM_SuperpixelsOurs(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  ul::frontend::SuperpixelConfig cfg;
  cfg.weight_drop_bits = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(ul::frontend::ComputeSuperpixels(fx->scene.image, cfg));
  state.SetItemsProcessed(state.iterations() * fx->scene.image.total());
  state.counters["weight_drop_bits"] = cfg.weight_drop_bits;
}
BENCHMARK(BM_SuperpixelsOurs)->Arg(9)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_SuperpixelsOpenCV(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  const ul::frontend::SuperpixelConfig cfg;
  auto seg = cv::ximgproc::segmentation::createGraphSegmentation(cfg.sigma, cfg.k, cfg.min_size);
  cv::Mat labels;
  for (auto _ : state) {
    seg->processImage(fx->scene.image, labels);
    benchmark::DoNotOptimize(labels.data);
  }
  state.SetItemsProcessed(state.iterations() * fx->scene.image.total());
}
BENCHMARK(BM_SuperpixelsOpenCV)->Unit(benchmark::kMillisecond);

// One image row of edge weights, SIMD (arg 1) against the scalar reference (arg 0).
void BM_EdgeWeights(benchmark::State& state) {
  const size_t n = 1241 * 376;
  std::vector<float> a(3 * n, 10.0f), b(3 * n, 20.0f), out(n);
  for (size_t i = 0; i < a.size(); ++i) a[i] = static_cast<float>(i % 251);
  auto* fn = state.range(0) ? ul::kernels::EdgeWeights : ul::kernels::EdgeWeightsRef;
  for (auto _ : state) {
    fn(a.data(), a.data() + n, a.data() + 2 * n, b.data(), b.data() + n, b.data() + 2 * n, n, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(state.range(0) ? ul::simd::DispatchedTargetName() : "scalar reference");
}
BENCHMARK(BM_EdgeWeights)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_PlanesInView(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  for (auto _ : state) benchmark::DoNotOptimize(ul::frontend::SegmentPlanes(fx->view.xyz_cam0, ul::frontend::PlaneConfig()));
  state.SetItemsProcessed(state.iterations() * fx->view.size());
}
BENCHMARK(BM_PlanesInView)->Unit(benchmark::kMillisecond);

void BM_PlanesWholeScan(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  for (auto _ : state) benchmark::DoNotOptimize(ul::frontend::SegmentPlanes(fx->all_cam0, ul::frontend::PlaneConfig()));
  state.SetItemsProcessed(state.iterations() * fx->all_cam0.size());
}
BENCHMARK(BM_PlanesWholeScan)->Unit(benchmark::kMillisecond);

void BM_FeaturesAllInView(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  auto planes = ul::frontend::SegmentPlanes(fx->view.xyz_cam0, ul::frontend::PlaneConfig());
  if (!planes.ok()) {
    state.SkipWithError("planes failed");
    return;
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(ul::frontend::ComputePointFeatures(fx->scene.image, fx->view.pixel, planes->normal, fx->up));
  }
  state.SetItemsProcessed(state.iterations() * fx->view.size());
}
BENCHMARK(BM_FeaturesAllInView)->Unit(benchmark::kMillisecond);

void BM_FrontendWhole(benchmark::State& state) {
  UL_FIXTURE_OR_SKIP(state);
  for (auto _ : state) {
    benchmark::DoNotOptimize(ul::frontend::RunFrontend(fx->scene.image, fx->view, fx->up, FrontendConfig()));
  }
}
BENCHMARK(BM_FrontendWhole)->Unit(benchmark::kMillisecond);

}  // namespace

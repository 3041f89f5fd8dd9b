// bench/mrf_bench.cc
// Spatio-temporal MRF (paper Sect. 6): TRW-S and BP time per iteration on random graphs with
// general 7-label matrices (1k-100k nodes, 2.43 edges per node), the min-convolution kernel
// against its scalar reference, and Embree scan-mesh building and temporal linking on KITTI.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include "engine/io/kitti.h"
#include "engine/mrf/bp.h"
#include "engine/mrf/message_graph.h"
#include "engine/mrf/random_model.h"
#include "engine/mrf/temporal_links.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/voxel_patches.h"
#include "simd/targets.h"

namespace {

using namespace ul;

const mrf::PairwiseModel& RandomGraph(int nodes) {
  static std::map<int, mrf::PairwiseModel> cache;
  auto it = cache.find(nodes);
  if (it == cache.end()) {
    const int edges = int(std::lround(nodes * 7300.0 / 3000.0));
    it = cache.emplace(nodes, mrf::MakeRandomModel({.num_nodes = nodes, .num_labels = 7,
                                                    .num_edges = edges, .locality = 50,
                                                    .seed = 42}))
             .first;
  }
  return it->second;
}

// Manual time = the solver's own per-iteration clock (setup of the padded layout excluded).
void BM_TrwsIteration(benchmark::State& state) {
  const auto& model = RandomGraph(int(state.range(0)));
  for (auto _ : state) {
    auto r = mrf::SolveTrws(model, {.max_iterations = 5, .bound_tolerance = -1,
                                    .gap_tolerance = -1, .polish_sweeps = 0, .labels_every = 5});
    state.SetIterationTime(r->ms_per_iteration / 1000.0);
    state.counters["cpu_ms_per_iter"] = r->cpu_ms_per_iteration;
  }
  state.SetItemsProcessed(state.iterations() * int64_t(model.num_edges()));
  state.SetLabel(std::string("simd_target=") + simd::DispatchedTargetName());
}
BENCHMARK(BM_TrwsIteration)->Arg(1000)->Arg(3000)->Arg(10000)->Arg(100000)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_BpIteration(benchmark::State& state) {
  const auto& model = RandomGraph(int(state.range(0)));
  for (auto _ : state) {
    auto r = mrf::SolveBp(model, {.max_iterations = 5, .tolerance = -1});
    state.SetIterationTime(r->ms_per_iteration / 1000.0);
  }
  state.SetItemsProcessed(state.iterations() * int64_t(model.num_edges()));
}
BENCHMARK(BM_BpIteration)->Arg(3000)->UseManualTime()->Unit(benchmark::kMillisecond);

// One message (7 labels): padded fixed-width kernel vs the scalar reference.
void MinConvolveArgs(std::vector<float>* h, std::vector<float>* M, std::vector<float>* Mp) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  h->assign(8, 0.0f);
  M->resize(49);
  Mp->assign(64, 0.0f);
  for (int r = 0; r < 7; ++r) {
    (*h)[r] = uni(rng);
    for (int c = 0; c < 7; ++c) (*Mp)[r * 8 + c] = (*M)[r * 7 + c] = uni(rng);
  }
}
void BM_MinConvolveRef(benchmark::State& state) {
  std::vector<float> h, M, Mp, out(8);
  MinConvolveArgs(&h, &M, &Mp);
  for (auto _ : state) {
    benchmark::DoNotOptimize(mrf::internal::MinConvolveRef(h.data(), M.data(), 7, out.data()));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_MinConvolveRef);
void BM_MinConvolve(benchmark::State& state) {
  std::vector<float> h, M, Mp, out(8);
  MinConvolveArgs(&h, &M, &Mp);
  for (auto _ : state) {
    benchmark::DoNotOptimize(mrf::internal::MinConvolve(h.data(), Mp.data(), 7, 8, out.data()));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string("simd_target=") + simd::DispatchedTargetName());
}
BENCHMARK(BM_MinConvolve);

struct KittiPair {
  bool ok = false;
  io::Scene a, b;
  mrf::VoxelPatches pa, pb;
  Eigen::Matrix4d T_cam0_lidar;
};
const KittiPair& LoadPair() {
  static KittiPair pair = [] {
    KittiPair p;
    const std::filesystem::path seq = "/work/shared/data/semantickitti-mini/sequences/00";
    auto calib = io::LoadCalibration(seq / "calib.txt");
    auto poses = io::LoadPoses(seq / "poses.txt");
    if (!calib.ok() || !poses.ok() || poses->size() < 2) return p;
    auto a = io::LoadScene(seq, "000000", 0, *calib, (*poses)[0]);
    auto b = io::LoadScene(seq, "000001", 1, *calib, (*poses)[1]);
    if (!a.ok() || !b.ok()) return p;
    p.a = std::move(*a);
    p.b = std::move(*b);
    auto patches = [&](const io::Scene& s) {
      const auto view = io::ProjectToCamera(*calib, s.points, s.image.cols, s.image.rows);
      std::vector<uint8_t> in(s.points.size(), 0);
      for (uint32_t k : view.point) in[k] = 1;
      return mrf::MakeVoxelPatches(s.points, in);
    };
    p.pa = patches(p.a);
    p.pb = patches(p.b);
    p.T_cam0_lidar = calib->T_cam0_lidar;
    p.ok = true;
    return p;
  }();
  return pair;
}

void BM_ScanSceneBuild(benchmark::State& state) {
  const auto& p = LoadPair();
  if (!p.ok) {
    state.SkipWithError("KITTI mini data missing (/work/shared/data/semantickitti-mini)");
    return;
  }
  const mrf::LinkFrame f{p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar};
  for (auto _ : state) benchmark::DoNotOptimize(mrf::ScanScene::Build(f).value());
  state.SetItemsProcessed(state.iterations() * int64_t(p.a.points.size()));
}
BENCHMARK(BM_ScanSceneBuild)->Unit(benchmark::kMillisecond);

void BM_LinkPatches(benchmark::State& state) {
  const auto& p = LoadPair();
  if (!p.ok) {
    state.SkipWithError("KITTI mini data missing (/work/shared/data/semantickitti-mini)");
    return;
  }
  auto scene = mrf::ScanScene::Build(
                   {p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar})
                   .value();
  const mrf::LinkFrame later{p.b.points, p.pb.patch_of_point, p.b.T_world_cam0, p.T_cam0_lidar};
  mrf::LinkStats stats;
  for (auto _ : state) benchmark::DoNotOptimize(mrf::LinkPatches(*scene, later, {}, &stats).value());
  state.SetItemsProcessed(state.iterations() * int64_t(stats.rays));
}
BENCHMARK(BM_LinkPatches)->Unit(benchmark::kMillisecond);

}  // namespace

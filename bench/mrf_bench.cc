// bench/mrf_bench.cc
// Spatio-temporal MRF (paper Sect. 6): TRW-S and BP time per iteration on random graphs with
// general 7-label matrices (1k-100k nodes, 2.43 edges per node), the min-convolution kernel
// against its scalar reference, and Embree scan-mesh building and temporal linking on KITTI
// (with its pieces: per-point polar coordinates, the mesh before Embree, each against its
// plain reference).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <random>

#include <tbb/task_arena.h>

#include "engine/io/kitti.h"
#include "engine/mrf/bp.h"
#include "engine/mrf/message_graph.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/random_model.h"
#include "engine/mrf/scan_polar.h"
#include "engine/mrf/temporal_links.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/trws_passes.h"
#include "engine/mrf/uai.h"
#include "engine/mrf/voxel_patches.h"
#include "engine/mrf/window_mrf.h"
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

// LoadPair(), or null with the benchmark skipped when the KITTI data is not there.
const KittiPair* LoadPairOrSkip(benchmark::State& state) {
  const KittiPair& p = LoadPair();
  if (p.ok) return &p;
  state.SkipWithError("KITTI mini data missing (/work/shared/data/semantickitti-mini)");
  return nullptr;
}

void BM_ScanSceneBuild(benchmark::State& state) {
  const KittiPair* pair = LoadPairOrSkip(state);
  if (pair == nullptr) return;
  const KittiPair& p = *pair;
  const mrf::LinkFrame f{p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar};
  for (auto _ : state) benchmark::DoNotOptimize(mrf::ScanScene::Build(f).value());
  state.SetItemsProcessed(state.iterations() * int64_t(p.a.points.size()));
}
BENCHMARK(BM_ScanSceneBuild)->Unit(benchmark::kMillisecond);

// The same in a one-thread TBB arena, as `label --threads 1` builds it: Embree's BVH build then
// runs on the calling thread, so its CPU time is all of the build's.
void BM_ScanSceneBuildOneThread(benchmark::State& state) {
  const KittiPair* pair = LoadPairOrSkip(state);
  if (pair == nullptr) return;
  const KittiPair& p = *pair;
  const mrf::LinkFrame f{p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar};
  tbb::task_arena arena(1);
  std::shared_ptr<const mrf::ScanScene> scene;
  for (auto _ : state) {
    arena.execute([&] { scene = mrf::ScanScene::Build(f).value(); });
    benchmark::DoNotOptimize(scene);
  }
  state.SetItemsProcessed(state.iterations() * int64_t(p.a.points.size()));
  state.counters["triangles"] = double(scene->num_triangles());
  state.counters["core_triangles"] = double(scene->num_core_triangles());
  state.counters["vertices"] = double(scene->num_vertices());
}
BENCHMARK(BM_ScanSceneBuildOneThread)->Unit(benchmark::kMillisecond);

void BM_LinkPatches(benchmark::State& state) {
  const KittiPair* pair = LoadPairOrSkip(state);
  if (pair == nullptr) return;
  const KittiPair& p = *pair;
  auto scene = mrf::ScanScene::Build(
                   {p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar})
                   .value();
  const mrf::LinkFrame later{p.b.points, p.pb.patch_of_point, p.b.T_world_cam0, p.T_cam0_lidar};
  mrf::LinkStats stats;
  for (auto _ : state) benchmark::DoNotOptimize(mrf::LinkPatches(*scene, later, {}, &stats).value());
  state.SetItemsProcessed(state.iterations() * int64_t(stats.rays));
  state.counters["rays"] = double(stats.rays);
  state.counters["outside_core"] = double(stats.outside_core);
  state.counters["landed"] = double(stats.landed);
}
BENCHMARK(BM_LinkPatches)->Unit(benchmark::kMillisecond);

// Azimuth, range and slope of every point of a KITTI scan: arg 0 the scalar expressions
// (std::atan2, std::sqrt, the division: what ScanScene::Build computed per point before),
// arg 1 ScanPolar (the same values in Highway lanes).
void BM_ScanPolar(benchmark::State& state) {
  const KittiPair* pair = LoadPairOrSkip(state);
  if (pair == nullptr) return;
  const KittiPair& p = *pair;
  const auto& pts = p.a.points;
  std::vector<float> az(pts.size()), range(pts.size()), slope(pts.size());
  for (auto _ : state) {
    if (state.range(0) == 0) {
      for (size_t k = 0; k < pts.size(); ++k) {
        az[k] = std::atan2(pts[k].y, pts[k].x);
        range[k] = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y + pts[k].z * pts[k].z);
        const float rho = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y);
        slope[k] = rho > 0.0f ? pts[k].z / rho : std::numeric_limits<float>::quiet_NaN();
      }
    } else {
      mrf::ScanPolar(pts, az.data(), range.data(), slope.data());
    }
    benchmark::DoNotOptimize(az.data());
    benchmark::DoNotOptimize(slope.data());
  }
  state.SetItemsProcessed(state.iterations() * int64_t(pts.size()));
  state.SetLabel(std::string("simd_target=") + simd::DispatchedTargetName());
}
BENCHMARK(BM_ScanPolar)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The scan mesh before Embree (rings, sector, triangles, core filter) of a KITTI scan: arg 0
// MeshScanRef (the plain version, as Build did it before), arg 1 MeshScan.
void BM_MeshScan(benchmark::State& state) {
  const KittiPair* pair = LoadPairOrSkip(state);
  if (pair == nullptr) return;
  const KittiPair& p = *pair;
  const mrf::LinkFrame f{p.a.points, p.pa.patch_of_point, p.a.T_world_cam0, p.T_cam0_lidar};
  mrf::internal::ScanMesh mesh;
  for (auto _ : state) {
    if (state.range(0) == 0) {
      mesh = mrf::internal::MeshScanRef(f, {});
    } else {
      mrf::internal::MeshScan(f, {}, &mesh);
    }
    benchmark::DoNotOptimize(mesh.triangles.data());
  }
  state.counters["triangles"] = double(mesh.triangles.size() / 3);
  state.counters["core_triangles"] = double(mesh.core_triangles.size() / 3);
}
BENCHMARK(BM_MeshScan)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

// A window shaped like the labeller's on KITTI (semantickitti-mini, the `--dump-mrf` windows):
// 3 frames of 490 patches, each joined to the ~125 patches whose superpixels touch or share its
// own (stand-in: patches placed along the scan's azimuth, joined within 0.13 of the axis), one
// temporal link per patch to the nearest patch of the frame before, K = 5 (semantickitti class
// map), peaked posteriors, lambda_s 0.02, lambda_t 0.3 (the labeller's defaults).
struct ShapedWindow {
  std::vector<std::vector<float>> posteriors;
  std::vector<std::vector<std::pair<int32_t, int32_t>>> spatial;
  std::vector<std::vector<mrf::PatchLink>> links;  // links[f]: frame f-1 -> f
  std::vector<float> spatial_costs, temporal_costs;
};
const ShapedWindow& KittiShapedWindow() {
  static const ShapedWindow w = [] {
    constexpr int kFrames = 3, kPatches = 490, K = 5;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    ShapedWindow s;
    std::vector<std::vector<float>> where(kFrames);
    for (int f = 0; f < kFrames; ++f) {
      auto& x = where[f];
      for (int p = 0; p < kPatches; ++p) x.push_back(uni(rng));
      std::sort(x.begin(), x.end());
      std::vector<float> post;
      for (int p = 0; p < kPatches; ++p) {
        const int truth = int(x[p] * 17) % K;  // runs of one class along the axis
        float row[K], sum = 0;
        for (int k = 0; k < K; ++k) sum += row[k] = uni(rng) + (k == truth ? 1.5f : 0.0f);
        for (int k = 0; k < K; ++k) post.push_back(row[k] / sum);
      }
      s.posteriors.push_back(std::move(post));
      std::vector<std::pair<int32_t, int32_t>> edges;
      for (int a = 0; a < kPatches; ++a) {
        for (int b = a + 1; b < kPatches && x[b] - x[a] < 0.13f; ++b) edges.emplace_back(a, b);
      }
      s.spatial.push_back(std::move(edges));
      std::vector<mrf::PatchLink> links;
      if (f > 0) {
        for (int p = 0; p < kPatches; ++p) {
          const auto& e = where[f - 1];
          const int q = int(std::lower_bound(e.begin(), e.end(), x[p]) - e.begin());
          links.push_back({std::min(q, kPatches - 1), p, 10});
        }
      }
      s.links.push_back(std::move(links));
    }
    mrf::LabelCooccurrence cooc(K);
    for (int n = 0; n < 20000; ++n) {
      const int a = int(uni(rng) * K) % K;
      cooc.AddEdge(a, uni(rng) < 0.7f ? a : int(uni(rng) * K) % K);
    }
    s.spatial_costs = mrf::SpatialCostMatrix(cooc, 0.02f).value();
    s.temporal_costs = mrf::TemporalPottsMatrix(K, 0.3f).value();
    return s;
  }();
  return w;
}
// frames [first, first + count) of the shaped window (count 1 without links: the spatial MRF).
Result<mrf::WindowMrf> BuildShapedWindow(int first, int count, bool temporal) {
  const ShapedWindow& s = KittiShapedWindow();
  std::vector<mrf::WindowFrame> frames;
  std::vector<mrf::WindowLinks> links;
  for (int f = first; f < first + count; ++f) {
    frames.push_back({int32_t(s.posteriors[f].size() / 5), s.posteriors[f], s.spatial[f]});
    if (temporal && f > first) links.push_back({f - first - 1, f - first, s.links[f]});
  }
  return mrf::BuildWindowMrf(frames, links, {s.spatial_costs, s.temporal_costs}, 5);
}

// The labeller's two MRF solves per frame (LabelConfig::trws: 10 iterations, other defaults):
// arg 0 = the one-frame spatial MRF, arg 1 = the 3-frame window. Includes the padded layout.
// Arg 2: the window with labels read off once, at the end (what the message passes alone cost).
void BM_TrwsKittiShaped(benchmark::State& state) {
  const bool window = state.range(0) >= 1;
  const int labels_every = state.range(0) == 2 ? 10 : 1;
  const mrf::WindowMrf w = BuildShapedWindow(window ? 0 : 2, window ? 3 : 1, window).value();
  double energy = 0;
  for (auto _ : state) {
    auto r = mrf::SolveTrws(w.model, {.max_iterations = 10, .labels_every = labels_every});
    energy = r->energy;
    benchmark::DoNotOptimize(r);
  }
  state.counters["nodes"] = w.model.num_nodes();
  state.counters["edges"] = double(w.model.num_edges());
  state.counters["energy"] = energy;
  state.SetLabel(std::string(window ? "window" : "spatial") +
                 (labels_every > 1 ? " labels at the end" : "") +
                 " simd_target=" + simd::DispatchedTargetName());
}
BENCHMARK(BM_TrwsKittiShaped)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// Assembling the window (unaries, spatial edge dedup, links) from the per-frame inputs.
void BM_BuildKittiShapedWindow(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(BuildShapedWindow(0, 3, true).value());
}
BENCHMARK(BM_BuildKittiShapedWindow)->Unit(benchmark::kMillisecond);

// A real window written by `urbanlabel label --dump-mrf DIR` (UL_BENCH_UAI=DIR/<seq>_<frame>.uai),
// its per-edge UAI tables pooled back into the few distinct matrices the labeller built it from.
// Arg: TrwsOptions::labels_every (1, the labeller's, reads labels off every iteration).
// The window of UL_BENCH_UAI, or nullptr (the benchmark skipped) when it is not set.
const mrf::PairwiseModel* DumpedWindow(benchmark::State& state) {
  const char* path = std::getenv("UL_BENCH_UAI");
  if (path == nullptr) {
    state.SkipWithError("set UL_BENCH_UAI to a window from `urbanlabel label --dump-mrf`");
    return nullptr;
  }
  static const mrf::PairwiseModel model = [&] {
    const mrf::PairwiseModel read = mrf::ReadUai(path).value();
    mrf::PairwiseModel pooled(read.num_nodes(), read.num_labels());
    for (int i = 0; i < read.num_nodes(); ++i) {
      std::copy(read.unary(i).begin(), read.unary(i).end(), pooled.unary(i).begin());
    }
    std::map<std::vector<float>, int> ids;
    for (const mrf::Edge& e : read.edges()) {
      const auto m = read.matrix(e.matrix);
      std::vector<float> key(m.begin(), m.end());
      auto it = ids.find(key);
      if (it == ids.end()) it = ids.emplace(key, pooled.AddMatrix(key).value()).first;
      (void)pooled.AddEdge(e.s, e.t, it->second);
    }
    return pooled;
  }();
  return &model;
}
void BM_TrwsDumpedWindow(benchmark::State& state) {
  const mrf::PairwiseModel* dumped = DumpedWindow(state);
  if (dumped == nullptr) return;
  const mrf::PairwiseModel& model = *dumped;
  double energy = 0;
  for (auto _ : state) {
    auto r = mrf::SolveTrws(model, {.max_iterations = 10, .labels_every = int(state.range(0))});
    energy = r->energy;
    benchmark::DoNotOptimize(r);
  }
  state.counters["nodes"] = model.num_nodes();
  state.counters["edges"] = double(model.num_edges());
  state.counters["matrices"] = double(model.num_matrices());
  state.counters["energy"] = energy;
  state.SetLabel(std::string("simd_target=") + simd::DispatchedTargetName());
}
BENCHMARK(BM_TrwsDumpedWindow)->Arg(1)->Arg(5)->Arg(10)->Unit(benchmark::kMillisecond);

// The pieces of one TRW-S iteration on the shaped KITTI window, each alone (CPU ms per call):
// 0 forward pass, 1 backward pass, 2 labelling read off the messages, 3 ICM polish (5 sweeps),
// 5 labelling read off in descending order (its messages, from lower nodes, are scattered rows).
// Second arg: 1 = the 3-frame window, 0 = one frame (its messages fit in L2).
// 4: building the padded layout (BuildMessageGraph). Second arg 2: the window of UL_BENCH_UAI.
void BM_TrwsPiecesKittiShaped(benchmark::State& state) {
  const bool window = state.range(1) == 1;
  const mrf::PairwiseModel* dumped = nullptr;
  if (state.range(1) == 2 && (dumped = DumpedWindow(state)) == nullptr) return;
  const mrf::WindowMrf w = BuildShapedWindow(window ? 0 : 2, window ? 3 : 1, window).value();
  const mrf::PairwiseModel& model = dumped != nullptr ? *dumped : w.model;
  const mrf::internal::MessageGraph g = mrf::internal::BuildMessageGraph(model);
  std::vector<float> gamma(g.num_nodes);
  for (int i = 0; i < g.num_nodes; ++i) {
    gamma[i] = 1.0f / float(std::max({1, g.adj_mid[i] - g.adj_begin[i], g.adj_begin[i + 1] - g.adj_mid[i]}));
  }
  std::vector<float> msg(g.a.size() * g.padded, 0.0f);
  for (int it = 0; it < 3; ++it) {  // settled-ish messages
    mrf::internal::TrwsForwardPass(g, gamma.data(), msg.data());
    mrf::internal::TrwsBackwardPass(g, gamma.data(), msg.data(), 0.0);
  }
  std::vector<int> labels;
  mrf::internal::ExtractStoredLabels(g, false, msg.data(), &labels);
  mrf::internal::IcmScratch scratch;
  const std::vector<float> settled = msg;
  for (auto _ : state) {
    switch (state.range(0)) {
      case 0: mrf::internal::TrwsForwardPass(g, gamma.data(), msg.data()); break;
      case 1: benchmark::DoNotOptimize(mrf::internal::TrwsBackwardPass(g, gamma.data(), msg.data(), 0.0)); break;
      case 2: mrf::internal::ExtractStoredLabels(g, false, settled.data(), &labels); break;
      case 5: mrf::internal::ExtractStoredLabels(g, true, settled.data(), &labels); break;
      case 4: benchmark::DoNotOptimize(mrf::internal::BuildMessageGraph(model)); break;
      default: {
        std::vector<int> x = labels;
        mrf::internal::PolishIcm(g, 5, &x, &scratch);
        benchmark::DoNotOptimize(x);
      }
    }
  }
  state.SetLabel(std::string("simd_target=") + simd::DispatchedTargetName());
}
BENCHMARK(BM_TrwsPiecesKittiShaped)->ArgsProduct({{0, 1, 2, 3, 4, 5}, {0, 1, 2}})->Unit(benchmark::kMicrosecond);

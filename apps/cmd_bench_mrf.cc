// apps/cmd_bench_mrf.cc
// `urbanlabel bench mrf`: TRW-S ms per iteration on random general-matrix graphs (1k-100k
// nodes, 7 labels), and per-window graph building (Embree scan meshes, temporal links, spatial
// assembly) and inference times on KITTI scans (paper Sect. 6, Table 4: 63.5 ms construction,
// 6 ms inference per scene). Patches come from engine/frontend (or, --patches voxel, the voxel
// stand-in of engine/mrf/voxel_patches.h); posteriors are seeded pseudo-random.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "apps/bench_stats.h"
#include "apps/command_registry.h"
#include "engine/io/atomic_file.h"
#include "engine/frontend/frontend.h"
#include "engine/io/kitti.h"
#include "engine/mrf/bp.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/random_model.h"
#include "engine/mrf/temporal_links.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/voxel_patches.h"
#include "engine/mrf/window_mrf.h"
#include "simd/targets.h"

namespace ul::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
double Max(const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); }

constexpr int kClasses = 7;  // paper7

struct BenchArgs {
  std::string data;
  std::string json;
  int window = 3;
  int repeats = 3;
  std::string patches = "frontend";
};

// Random graphs shaped like the published reference measurement: 7,300 edges per 3,000 nodes.
nlohmann::json BenchRandomGraphs(int repeats) {
  nlohmann::json out = nlohmann::json::object();
  std::printf("TRW-S / BP on random graphs (7 labels, general matrices, %.3f edges per node)\n",
              7300.0 / 3000.0);
  std::printf("(messages: labelling read off only at the end, as a reference solver times it;"
              " +labels: labelling and energy every iteration, the default; cpu: thread CPU"
              " time, the rest wall time)\n");
  std::printf("%8s %8s %14s %14s %15s %12s\n", "nodes", "edges", "messages ms", "messages cpu",
              "+labels ms", "bp ms");
  for (const int n : {1000, 3000, 10000, 100000}) {
    const int edges = int(std::lround(n * 7300.0 / 3000.0));
    const mrf::PairwiseModel model = mrf::MakeRandomModel(
        {.num_nodes = n, .num_labels = 7, .num_edges = edges, .locality = 50, .seed = 42});
    const int iters = n >= 100000 ? 5 : 20;
    std::vector<double> trws_ms, pure_ms, bp_ms, pure_cpu_ms;
    for (int r = 0; r < repeats; ++r) {
      auto t = mrf::SolveTrws(model, {.max_iterations = iters, .bound_tolerance = -1,
                                      .gap_tolerance = -1, .polish_sweeps = 0});
      auto pure = mrf::SolveTrws(model, {.max_iterations = iters, .bound_tolerance = -1,
                                         .gap_tolerance = -1, .polish_sweeps = 0,
                                         .labels_every = iters});
      auto b = mrf::SolveBp(model, {.max_iterations = iters, .tolerance = -1});
      if (!t.ok() || !pure.ok() || !b.ok()) throw CommandError{"bench mrf: solver failed on a random graph"};
      trws_ms.push_back(t->ms_per_iteration);
      pure_ms.push_back(pure->ms_per_iteration);
      pure_cpu_ms.push_back(pure->cpu_ms_per_iteration);
      bp_ms.push_back(b->ms_per_iteration);
    }
    std::printf("%8d %8d %14.3f %14.3f %15.3f %12.3f\n", n, edges, Median(pure_ms),
                Median(pure_cpu_ms), Median(trws_ms), Median(bp_ms));
    out["trws_cpu_ms_per_iteration"][std::to_string(n)] = Median(pure_cpu_ms);
    out["trws_with_labels_ms_per_iteration"][std::to_string(n)] = Median(trws_ms);
    out["trws_ms_per_iteration"][std::to_string(n)] = Median(pure_ms);
    out["bp_ms_per_iteration"][std::to_string(n)] = Median(bp_ms);
    out["edges"][std::to_string(n)] = edges;
  }
  // Quality on the 3k graph: energies after 50 iterations, and TRW-S's bound.
  const mrf::PairwiseModel model = mrf::MakeRandomModel(
      {.num_nodes = 3000, .num_labels = 7, .num_edges = 7300, .locality = 50, .seed = 42});
  const auto t = mrf::SolveTrws(model, {.max_iterations = 50}).value();
  const auto b = mrf::SolveBp(model, {.max_iterations = 50}).value();
  std::printf("3k graph, 50 iterations: TRW-S energy %.3f (bound %.3f), BP energy %.3f\n",
              t.energy, t.lower_bound, b.energy);
  out["quality_3k"] = {{"trws_energy", t.energy}, {"trws_bound", t.lower_bound},
                       {"bp_energy", b.energy}, {"trws_iterations", t.iterations}};
  return out;
}

struct PreparedFrame {
  io::Scene scene;
  mrf::VoxelPatches patches;
  std::vector<float> posteriors;     // patches x K
  std::vector<int32_t> patch_label;  // majority raw label (low 16 bits), -1 without labels
};

PreparedFrame Prepare(const fs::path& seq_dir, const std::string& frame, size_t index,
                      const io::Calibration& calib, const Eigen::Matrix4d& pose,
                      bool use_frontend) {
  auto scene = io::LoadScene(seq_dir, frame, index, calib, pose);
  if (!scene.ok()) throw CommandError{scene.status().message()};
  PreparedFrame f{std::move(*scene), {}, {}, {}};
  const auto view = io::ProjectToCamera(calib, f.scene.points, f.scene.image.cols,
                                        f.scene.image.rows);
  if (use_frontend) {
    // The front end's patches (SPEC section 2, step 3), mapped from CameraView to scan indices.
    auto fr = frontend::RunFrontend(f.scene.image, view, frontend::VerticalAxisCam0(calib), {});
    if (!fr.ok()) throw CommandError{"bench mrf: front end on frame " + frame + ": " +
                                     fr.status().message()};
    const auto& pr = fr->patches;
    f.patches.patch_of_point.assign(f.scene.points.size(), -1);
    for (size_t k = 0; k < view.size(); ++k) {
      f.patches.patch_of_point[view.point[k]] = pr.patch_of_point[k];
    }
    for (const auto& patch : pr.patches) f.patches.patch_size.push_back(int32_t(patch.points.size()));
    for (auto [a, b] : pr.edges) f.patches.spatial_edges.emplace_back(a, b);
  } else {
    std::vector<uint8_t> in_view(f.scene.points.size(), 0);
    for (uint32_t k : view.point) in_view[k] = 1;
    f.patches = mrf::MakeVoxelPatches(f.scene.points, in_view);
  }
  // Seeded pseudo-posteriors (peaked, sum 1): the classifier is not part of this benchmark.
  std::mt19937 rng(uint32_t(std::hash<std::string>{}(f.scene.sequence + frame)));
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  f.posteriors.resize(size_t(f.patches.num_patches()) * kClasses);
  for (int32_t p = 0; p < f.patches.num_patches(); ++p) {
    float sum = 0.0f;
    float* row = f.posteriors.data() + size_t(p) * kClasses;
    for (int k = 0; k < kClasses; ++k) sum += row[k] = std::pow(uni(rng), 4.0f) + 1e-3f;
    for (int k = 0; k < kClasses; ++k) row[k] /= sum;
  }
  f.patch_label.assign(f.patches.num_patches(), -1);
  if (!f.scene.labels.empty()) {
    std::vector<std::map<uint32_t, int>> votes(f.patches.num_patches());
    for (size_t k = 0; k < f.scene.points.size(); ++k) {
      const int32_t p = f.patches.patch_of_point[k];
      if (p >= 0) ++votes[p][f.scene.labels[k] & 0xFFFFu];
    }
    for (int32_t p = 0; p < f.patches.num_patches(); ++p) {
      int best = 0;
      for (auto [label, n] : votes[p]) {
        if (n > best) best = n, f.patch_label[p] = int32_t(label);
      }
    }
  }
  return f;
}

nlohmann::json BenchWindows(const fs::path& root, int window, bool use_frontend) {
  nlohmann::json windows = nlohmann::json::array();
  std::vector<double> build_ms, inference_ms, scene_ms, link_ms, inference_cpu_ms;
  size_t links_total = 0, links_agree = 0, links_labelled = 0;
  mrf::LinkStats ray_totals;  // over every linked pair of frames
  std::vector<fs::path> seqs;
  for (const auto& e : fs::directory_iterator(root / "sequences")) {
    if (fs::is_directory(e.path() / "velodyne")) seqs.push_back(e.path());
  }
  std::sort(seqs.begin(), seqs.end());
  std::printf("\nwindows of %d frames, history depth 1, on %s\n", window, root.c_str());
  std::printf("patches: %s; posteriors seeded pseudo-random (the classifier is not timed here)\n",
              use_frontend ? "engine/frontend (superpixels x plane segments)"
                           : "voxel stand-in (2 m cells of camera-visible points, >= 10 points)");
  std::printf("%4s %6s %6s %7s %7s %9s %9s %9s %9s %9s %5s\n", "seq", "last", "nodes",
              "s_edges", "t_edges", "scene_ms", "link_ms", "build_ms", "infer_ms", "infer_cpu",
              "iters");
  for (const fs::path& seq_dir : seqs) {
    auto calib = io::LoadCalibration(seq_dir / "calib.txt");
    if (!calib.ok()) throw CommandError{calib.status().message()};
    auto poses = io::LoadPoses(seq_dir / "poses.txt");
    if (!poses.ok()) throw CommandError{poses.status().message()};
    std::vector<std::string> frames;
    for (const auto& e : fs::directory_iterator(seq_dir / "velodyne")) {
      if (e.path().extension() == ".bin") frames.push_back(e.path().stem().string());
    }
    std::sort(frames.begin(), frames.end());
    std::vector<PreparedFrame> prepared;
    for (size_t i = 0; i < frames.size() && i < poses->size(); ++i) {
      prepared.push_back(Prepare(seq_dir, frames[i], i, *calib, (*poses)[i], use_frontend));
    }
    // Spatial potentials from the stand-in labels' co-occurrence (eq. 22).
    mrf::LabelCooccurrence co(kClasses);
    for (const auto& f : prepared) {
      for (auto [a, b] : f.patches.spatial_edges) {
        const float* pa = f.posteriors.data() + size_t(a) * kClasses;
        const float* pb = f.posteriors.data() + size_t(b) * kClasses;
        co.AddEdge(int(std::max_element(pa, pa + kClasses) - pa),
                   int(std::max_element(pb, pb + kClasses) - pb));
      }
    }
    const mrf::WindowPotentials pot{mrf::SpatialCostMatrix(co).value(),
                                    mrf::TemporalPottsMatrix(kClasses).value()};
    auto link_frame = [&](size_t i) {
      const auto& f = prepared[i];
      return mrf::LinkFrame{f.scene.points, f.patches.patch_of_point, f.scene.T_world_cam0,
                            calib->T_cam0_lidar};
    };
    mrf::ScanSceneCache cache{size_t(window)};
    std::map<size_t, std::vector<mrf::PatchLink>> links_to_previous;  // by later frame
    for (size_t last = size_t(window) - 1; last < prepared.size(); ++last) {
      const size_t first = last + 1 - size_t(window);
      const auto t0 = Clock::now();
      double scene_time = 0.0, link_time = 0.0;
      for (size_t i = first + 1; i <= last; ++i) {
        if (links_to_previous.count(i)) continue;  // computed by an earlier window
        const auto s0 = Clock::now();
        auto scene = cache.Get(i - 1, link_frame(i - 1));
        if (!scene.ok()) throw CommandError{scene.status().message()};
        const auto s1 = Clock::now();
        mrf::LinkStats stats;
        auto links = mrf::LinkPatches(**scene, link_frame(i), {}, &stats);
        ray_totals.rays += stats.rays;
        ray_totals.outside_core += stats.outside_core;
        if (!links.ok()) throw CommandError{links.status().message()};
        const auto s2 = Clock::now();
        scene_time += Ms(s0, s1);
        link_time += Ms(s1, s2);
        for (const auto& l : *links) {
          const int32_t a = prepared[i - 1].patch_label[l.earlier];
          const int32_t b = prepared[i].patch_label[l.later];
          ++links_total;
          if (a >= 0 && b >= 0) ++links_labelled, links_agree += a == b;
        }
        links_to_previous[i] = std::move(*links);
      }
      std::vector<mrf::WindowFrame> wf;
      std::vector<mrf::WindowLinks> wl;
      for (size_t i = first; i <= last; ++i) {
        const auto& f = prepared[i];
        wf.push_back({f.patches.num_patches(), f.posteriors, f.patches.spatial_edges});
        if (i > first) wl.push_back({int32_t(i - 1 - first), int32_t(i - first), links_to_previous[i]});
      }
      auto mrf_window = mrf::BuildWindowMrf(wf, wl, pot, kClasses);
      if (!mrf_window.ok()) throw CommandError{mrf_window.status().message()};
      const auto t1 = Clock::now();
      const double cpu1 = mrf::ThreadCpuMs();
      auto solved = mrf::SolveTrws(mrf_window->model);
      const auto t2 = Clock::now();
      const double i_cpu = mrf::ThreadCpuMs() - cpu1;
      inference_cpu_ms.push_back(i_cpu);
      if (!solved.ok()) throw CommandError{solved.status().message()};
      const double b_ms = Ms(t0, t1), i_ms = Ms(t1, t2);
      build_ms.push_back(b_ms);
      inference_ms.push_back(i_ms);
      scene_ms.push_back(scene_time);
      link_ms.push_back(link_time);
      const std::string seq = seq_dir.filename().string();
      std::printf("%4s %6s %6d %7zu %7zu %9.2f %9.2f %9.2f %9.2f %9.2f %5d\n", seq.c_str(),
                  frames[last].c_str(), mrf_window->model.num_nodes(),
                  mrf_window->num_spatial_edges, mrf_window->num_temporal_edges, scene_time,
                  link_time, b_ms, i_ms, i_cpu, solved->iterations);
      windows.push_back({{"sequence", seq}, {"last_frame", frames[last]},
                         {"nodes", mrf_window->model.num_nodes()},
                         {"spatial_edges", mrf_window->num_spatial_edges},
                         {"temporal_edges", mrf_window->num_temporal_edges},
                         {"scene_ms", scene_time}, {"link_ms", link_time}, {"build_ms", b_ms},
                         {"inference_ms", i_ms}, {"inference_cpu_ms", i_cpu},
                         {"iterations", solved->iterations},
                         {"energy", solved->energy}, {"bound", solved->lower_bound}});
    }
  }
  std::printf("build_ms median %.2f max %.2f (scene mesh + BVH median %.2f, links median %.2f); "
              "inference_ms median %.2f max %.2f (thread CPU median %.2f) over %zu windows\n",
              Median(build_ms), Max(build_ms), Median(scene_ms), Median(link_ms),
              Median(inference_ms), Max(inference_ms), Median(inference_cpu_ms), build_ms.size());
  std::printf("rays cast %zu, outside the earlier scan's core mesh %zu (cast against its whole "
              "mesh, built then)\n", ray_totals.rays, ray_totals.outside_core);
  if (links_labelled > 0) {
    std::printf("temporal links joining patches of the same majority ground-truth label: "
                "%.3f (%zu of %zu labelled links)\n",
                double(links_agree) / double(links_labelled), links_agree, links_labelled);
  }
  nlohmann::json out;
  out["windows"] = windows;
  out["build_ms"] = {{"median", Median(build_ms)}, {"max", Max(build_ms)}};
  out["inference_ms"] = {{"median", Median(inference_ms)}, {"max", Max(inference_ms)}};
  out["inference_cpu_ms"] = {{"median", Median(inference_cpu_ms)}, {"max", Max(inference_cpu_ms)}};
  out["scene_ms_median"] = Median(scene_ms);
  out["rays"] = ray_totals.rays;
  out["rays_outside_core"] = ray_totals.outside_core;
  out["link_ms_median"] = Median(link_ms);
  out["link_label_agreement"] =
      links_labelled ? double(links_agree) / double(links_labelled) : 0.0;
  out["patches"] = use_frontend ? "engine/frontend"
                                : "voxel stand-in (engine/mrf/voxel_patches.h, 2 m, >= 10 points)";
  return out;
}

int RunBenchMrf(const BenchArgs& args) {
  nlohmann::json out = BenchRandomGraphs(std::max(1, args.repeats));
  out["simd_target"] = simd::DispatchedTargetName();
  fs::path root;
  if (!args.data.empty()) {
    root = args.data;
    if (!fs::is_directory(root / "sequences")) {
      throw CommandError{"bench mrf: '" + root.string() + "' has no sequences/ folder"};
    }
  } else {
    for (const fs::path& c : {fs::path(UL_SOURCE_DIR) / ".." / "shared" / "data" / "semantickitti-mini",
                             fs::path("/work/shared/data/semantickitti-mini")}) {
      if (fs::is_directory(c / "sequences")) {
        root = c;
        break;
      }
    }
  }
  if (root.empty()) {
    std::printf("\nno KITTI data found (give --data ROOT); windows skipped\n");
  } else {
    out["kitti"] = BenchWindows(root, args.window, args.patches == "frontend");
    out["build_ms"] = out["kitti"]["build_ms"];
    out["inference_ms"] = out["kitti"]["inference_ms"];
  }
  if (!args.json.empty()) {
    const Status s = io::WriteFileAtomic(args.json, out.dump(2) + "\n");
    if (!s.ok()) throw CommandError{s.message()};
  }
  return 0;
}

const CommandRegistrar kBenchMrf{
    "bench mrf", "Time TRW-S per iteration and per-window MRF building/inference on KITTI scans",
    [](CLI::App* sub) -> std::function<int()> {
      auto args = std::make_shared<BenchArgs>();
      sub->add_option("--data", args->data,
                      "KITTI root with sequences/ (default: ../shared/data/semantickitti-mini)");
      sub->add_option("--json", args->json, "also write the figures as JSON to this file");
      sub->add_option("--window", args->window, "frames per window (default 3)")
          ->check(CLI::Range(2, 20));
      sub->add_option("--patches", args->patches,
                      "frontend (default: engine/frontend) or voxel (the 2 m voxel stand-in)")
          ->check(CLI::IsMember({"frontend", "voxel"}));
      sub->add_option("--repeats", args->repeats, "timing repeats per random graph (median)")
          ->check(CLI::Range(1, 50));
      return [args] { return RunBenchMrf(*args); };
    }};

}  // namespace
}  // namespace ul::app

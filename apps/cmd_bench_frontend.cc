// apps/cmd_bench_frontend.cc
// `urbanlabel bench frontend`: per-stage median times of the scene front end (SPEC section 2,
// steps 1-4) on the real KITTI frames, with OpenCV's GraphSegmentation timed beside ours.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <ctime>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/ximgproc/segmentation.hpp>
#include <string>
#include <vector>

#include "apps/bench_stats.h"
#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/frontend/frontend.h"
#include "engine/io/atomic_file.h"
#include "simd/targets.h"

namespace ul::app {
namespace {

// Thread CPU time, not wall time: the machines this runs on are shared, and CPU time of the one
// thread doing the work is what a one-core figure means. Both implementations are timed alike.
double CpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

template <typename F>
double TimeMs(F&& f) {
  const double t0 = CpuMs();
  f();
  return CpuMs() - t0;
}

template <typename T>
T Check(Result<T> r, const std::string& where) {
  if (!r.ok()) throw CommandError{where + ": " + r.status().ToString()};
  return std::move(r).value();
}

struct Options {
  std::string data = DefaultKittiRoot();
  std::string json;
  int repeats = 3;
  int max_frames = 0;
  FrontendSettingsSource settings;
};

int Run(const Options& opt) {
  const auto frames = ListKittiFrames(opt.data);
  if (frames.empty()) throw CommandError{"no frames under '" + opt.data + "/sequences/*/image_2'"};
  const size_t num_frames = opt.max_frames > 0 ? std::min<size_t>(opt.max_frames, frames.size()) : frames.size();
  const frontend::FrontendConfig config = opt.settings.Load();
  const auto& sp = config.superpixels;
  auto opencv_seg = cv::ximgproc::segmentation::createGraphSegmentation(sp.sigma, sp.k, sp.min_size);

  std::vector<double> ours, theirs, planes, planes_all, patches, features, total;
  std::vector<double> num_sp, num_patches, num_points, num_all_points, rand_vs_opencv, num_edges;
  for (size_t f = 0; f < num_frames; ++f) {
    const auto& ref = frames[f];
    const io::Scene scene = LoadKittiFrame(opt.data, ref.sequence, ref.frame, ref.index);
    const io::CameraView view =
        io::ProjectToCamera(scene.calib, scene.points, scene.image.cols, scene.image.rows);
    const Eigen::Vector3f up = frontend::VerticalAxisCam0(scene.calib);
    // The whole scan in camera-0 coordinates: the planes stage's 120k-point figure.
    std::vector<Eigen::Vector3f> all_cam0;
    const Eigen::Matrix4f T = scene.calib.T_cam0_lidar.cast<float>();
    for (const auto& p : scene.points) {
      all_cam0.push_back((T * Eigen::Vector4f(p.x, p.y, p.z, 1.0f)).head<3>());
    }
    std::vector<double> t_ours, t_cv, t_planes, t_all, t_patches, t_feat, t_total;
    frontend::FrontendResult last;
    cv::Mat cv_labels;
    const std::string where = ref.sequence + "/" + ref.frame;
    for (int r = 0; r < opt.repeats; ++r) {
      // The stages of frontend::RunFrontend, each timed on its own.
      t_ours.push_back(TimeMs([&] {
        last.superpixels = Check(frontend::ComputeSuperpixels(scene.image, config.superpixels), where);
      }));
      t_planes.push_back(TimeMs([&] { last.planes = Check(frontend::SegmentPlanes(view.xyz_cam0, config.planes), where); }));
      t_patches.push_back(TimeMs([&] {
        last.patches = Check(frontend::BuildPatches(last.superpixels, view.pixel, view.xyz_cam0,
                                                    last.planes.segment, config.patches), where);
      }));
      t_feat.push_back(TimeMs([&] {
        std::vector<Eigen::Vector2f> px;
        std::vector<Eigen::Vector3f> normals;
        for (size_t i = 0; i < view.size(); ++i) {
          if (last.patches.patch_of_point[i] < 0) continue;
          px.push_back(view.pixel[i]);
          normals.push_back(last.planes.normal[i]);
        }
        last.features = Check(frontend::ComputePointFeatures(scene.image, px, normals, up), where);
      }));
      t_total.push_back(t_ours.back() + t_planes.back() + t_patches.back() + t_feat.back());
      t_cv.push_back(TimeMs([&] { opencv_seg->processImage(scene.image, cv_labels); }));
      t_all.push_back(TimeMs([&] { Check(frontend::SegmentPlanes(all_cam0, config.planes), where); }));
    }
    ours.push_back(Median(t_ours));
    theirs.push_back(Median(t_cv));
    planes.push_back(Median(t_planes));
    planes_all.push_back(Median(t_all));
    patches.push_back(Median(t_patches));
    features.push_back(Median(t_feat));
    total.push_back(Median(t_total));
    num_sp.push_back(last.superpixels.count);
    num_patches.push_back(static_cast<double>(last.patches.patches.size()));
    num_edges.push_back(static_cast<double>(last.patches.edges.size()));
    num_points.push_back(static_cast<double>(view.size()));
    num_all_points.push_back(static_cast<double>(all_cam0.size()));
    rand_vs_opencv.push_back(frontend::RandIndex(last.superpixels.labels, cv_labels));
    std::printf("%s/%s: superpixels %.1f ms (OpenCV %.1f ms), planes %.2f ms (all %zu points %.2f ms), "
                "patches %.2f ms, features %.2f ms; %d superpixels, %zu patches, %zu in-view points\n",
                ref.sequence.c_str(), ref.frame.c_str(), ours.back(), theirs.back(), planes.back(),
                all_cam0.size(), planes_all.back(), patches.back(), features.back(),
                last.superpixels.count, last.patches.patches.size(), view.size());
  }
  const double ratio = Median(theirs) / std::max(1e-9, Median(ours));
  std::printf("\nfront end, median per frame over %zu KITTI frames (%d repeats each), thread CPU time on one core, SIMD %s\n",
              num_frames, opt.repeats, simd::DispatchedTargetName().c_str());
  std::printf("settings: superpixels sigma %g k %g min_size %d weight_drop_bits %d; plane cells %g m; "
              "patches of >= %d points\n",
              sp.sigma, double(sp.k), sp.min_size, sp.weight_drop_bits, double(config.planes.cell_size_m),
              config.patches.min_points);
  std::printf("  superpixels (ours)          %8.2f ms\n", Median(ours));
  std::printf("  superpixels (OpenCV)        %8.2f ms   ratio OpenCV/ours %.2fx\n", Median(theirs), ratio);
  std::printf("  planes (in-view points)     %8.2f ms   (%.0f points)\n", Median(planes), Median(num_points));
  std::printf("  planes (whole scan)         %8.2f ms   (%.0f points)\n", Median(planes_all), Median(num_all_points));
  std::printf("  patches                     %8.2f ms   (%.0f patches, %.0f edges)\n", Median(patches),
              Median(num_patches), Median(num_edges));
  std::printf("  features                    %8.2f ms\n", Median(features));
  std::printf("  front end total             %8.2f ms   (%.0f superpixels)\n", Median(total), Median(num_sp));
  std::printf("  Rand index ours vs OpenCV   %8.4f\n", Median(rand_vs_opencv));
  if (!opt.json.empty()) {
    nlohmann::json j;
    j["frames"] = num_frames;
    j["repeats"] = opt.repeats;
    j["simd_target"] = simd::DispatchedTargetName();
    j["superpixels_ms"] = Median(ours);
    j["opencv_superpixels_ms"] = Median(theirs);
    j["superpixels_speedup"] = ratio;
    j["planes_ms"] = Median(planes);
    j["planes_whole_scan_ms"] = Median(planes_all);
    j["patches_ms"] = Median(patches);
    j["features_ms"] = Median(features);
    j["total_ms"] = Median(total);
    j["superpixels"] = Median(num_sp);
    j["patches"] = Median(num_patches);
    j["patch_edges"] = Median(num_edges);
    j["in_view_points"] = Median(num_points);
    j["scan_points"] = Median(num_all_points);
    j["rand_index_vs_opencv"] = Median(rand_vs_opencv);
    j["settings"] = {{"sigma", sp.sigma}, {"k", sp.k}, {"min_size", sp.min_size},
                     {"weight_drop_bits", sp.weight_drop_bits}, {"cell_size_m", config.planes.cell_size_m},
                     {"min_patch_points", config.patches.min_points}};
    const Status st = io::WriteFileAtomic(opt.json, j.dump(2) + "\n");
    if (!st.ok()) throw CommandError{st.ToString()};
  }
  return 0;
}

const CommandRegistrar kRegistrar(
    "bench frontend",
    "Per-stage median times of the front end on the KITTI frames, OpenCV's segmentation beside ours",
    [](CLI::App* sub) {
      auto opt = std::make_shared<Options>();
      sub->add_option("--data", opt->data, "KITTI root holding sequences/ (default: ../shared/data/semantickitti-mini)");
      sub->add_option("--json", opt->json, "also write the medians to this JSON file");
      sub->add_option("--repeats", opt->repeats, "timed runs per frame (median taken)")->check(CLI::Range(1, 1000));
      sub->add_option("--max-frames", opt->max_frames, "use at most this many frames (0: all)")->check(CLI::NonNegativeNumber);
      opt->settings.AddOptions(sub);
      return [opt] { return Run(*opt); };
    });

}  // namespace
}  // namespace ul::app

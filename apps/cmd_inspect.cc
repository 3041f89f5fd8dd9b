// apps/cmd_inspect.cc
// `urbanlabel inspect`: runs the front end (SPEC section 2, steps 1-4) on one KITTI frame and
// writes PNGs for a person to check: superpixels, plane segments, and the patch graph over the
// image (like Fig. 5 of Posner et al. 2009). The front end's settings come from a training
// config (`--config`, to try settings before training with them) or a model (`--model`, to see
// what it was trained with); the defaults otherwise.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/frontend/frontend.h"

namespace ul::app {
namespace {

struct Options {
  std::string data = DefaultKittiRoot();
  std::string sequence, frame, out;
  FrontendSettingsSource settings;
};

cv::Vec3b RandomColour(std::mt19937* rng) {
  std::uniform_int_distribution<int> c(40, 255);
  return cv::Vec3b(static_cast<uint8_t>(c(*rng)), static_cast<uint8_t>(c(*rng)), static_cast<uint8_t>(c(*rng)));
}

// Pixels whose right or lower neighbour has another label.
cv::Mat Boundaries(const cv::Mat& labels) {
  cv::Mat b(labels.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      const int l = labels.at<int32_t>(y, x);
      if ((x + 1 < labels.cols && labels.at<int32_t>(y, x + 1) != l) ||
          (y + 1 < labels.rows && labels.at<int32_t>(y + 1, x) != l)) {
        b.at<uint8_t>(y, x) = 255;
      }
    }
  }
  return b;
}

void Write(const std::filesystem::path& path, const cv::Mat& img) {
  if (!cv::imwrite(path.string(), img)) throw CommandError{"cannot write '" + path.string() + "'"};
  std::printf("wrote %s\n", path.string().c_str());
}

int Run(const Options& opt) {
  const frontend::FrontendConfig settings = opt.settings.Load();
  const auto frames = ListKittiFrames(opt.data);
  const FrameRef* ref = nullptr;
  for (const auto& f : frames) {
    if (f.sequence == opt.sequence && f.frame == opt.frame) ref = &f;
  }
  if (ref == nullptr) {
    throw CommandError{"no frame " + opt.sequence + "/" + opt.frame + " under '" + opt.data +
                       "/sequences' (expected sequences/" + opt.sequence + "/image_2/" + opt.frame + ".png)"};
  }
  const io::Scene scene = LoadKittiFrame(opt.data, ref->sequence, ref->frame, ref->index);
  io::CameraView view;
  auto result = frontend::RunFrontend(scene, settings, &view);
  if (!result.ok()) throw CommandError{result.status().ToString()};
  const frontend::FrontendResult& r = *result;
  std::error_code ec;
  std::filesystem::create_directories(opt.out, ec);
  if (ec) throw CommandError{"cannot create '" + opt.out + "': " + ec.message()};
  const std::filesystem::path out(opt.out);
  std::mt19937 rng(1);

  // 1. Superpixels: each filled with its mean colour, boundaries in white.
  {
    const auto& sp = r.superpixels;
    std::vector<cv::Vec3d> sum(sp.count, cv::Vec3d(0, 0, 0));
    for (int y = 0; y < scene.image.rows; ++y)
      for (int x = 0; x < scene.image.cols; ++x) {
        const cv::Vec3b c = scene.image.at<cv::Vec3b>(y, x);
        sum[sp.labels.at<int32_t>(y, x)] += cv::Vec3d(c[0], c[1], c[2]);
      }
    cv::Mat img(scene.image.size(), CV_8UC3);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const int l = sp.labels.at<int32_t>(y, x);
        const cv::Vec3d m = sum[l] / sp.size_px[l];
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uint8_t>(m[0]), cv::saturate_cast<uint8_t>(m[1]),
                                            cv::saturate_cast<uint8_t>(m[2]));
      }
    img.setTo(cv::Scalar(255, 255, 255), Boundaries(sp.labels));
    Write(out / "superpixels.png", img);
  }
  // 2. Planes: in-view points over the darkened image, a colour per planar segment, grey for
  // non-planar regions.
  {
    cv::Mat img = scene.image * 0.35;
    std::vector<cv::Vec3b> colour(r.planes.segments.size());
    for (auto& c : colour) c = RandomColour(&rng);
    for (size_t i = 0; i < view.size(); ++i) {
      const int s = r.planes.segment[i];
      const cv::Vec3b c = r.planes.segments[s].planar ? colour[s] : cv::Vec3b(110, 110, 110);
      cv::circle(img, cv::Point(static_cast<int>(view.pixel[i].x()), static_cast<int>(view.pixel[i].y())), 1,
                 cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    }
    Write(out / "planes.png", img);
  }
  // 3. Patch graph: superpixel boundaries, each patch's points, its centroid and its edges.
  {
    cv::Mat img = scene.image * 0.6;
    img.setTo(cv::Scalar(200, 200, 200), Boundaries(r.superpixels.labels));
    const auto& patches = r.patches.patches;
    std::vector<cv::Vec3b> colour(patches.size());
    for (auto& c : colour) c = RandomColour(&rng);
    for (size_t p = 0; p < patches.size(); ++p) {
      for (const uint32_t i : patches[p].points) {
        img.at<cv::Vec3b>(static_cast<int>(view.pixel[i].y()), static_cast<int>(view.pixel[i].x())) = colour[p];
      }
    }
    auto centre = [&](int p) {
      return cv::Point(static_cast<int>(patches[p].centroid_px.x()), static_cast<int>(patches[p].centroid_px.y()));
    };
    // Edges are many (patches sharing a large superpixel are all linked): drawn at 25% opacity.
    cv::Mat lines = img.clone();
    for (const auto& [a, b] : r.patches.edges) cv::line(lines, centre(a), centre(b), cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
    cv::addWeighted(img, 0.75, lines, 0.25, 0.0, img);
    for (size_t p = 0; p < patches.size(); ++p) {
      cv::circle(img, centre(static_cast<int>(p)), 3, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_AA);
    }
    Write(out / "patch_graph.png", img);
  }
  std::printf("%s/%s: %d superpixels, %zu plane segments (%d of %d cells planar), %zu in-view points, "
              "%zu patches (%zu points dropped in patches under %d points), %zu patch edges\n"
              "times: superpixels %.1f ms, planes %.1f ms, patches %.1f ms, features %.1f ms\n",
              ref->sequence.c_str(), ref->frame.c_str(), r.superpixels.count, r.planes.segments.size(),
              r.planes.num_planar_cells, r.planes.num_cells, view.size(), r.patches.patches.size(),
              r.patches.dropped_small_patch, settings.patches.min_points,
              r.patches.edges.size(), r.timings.superpixels_ms, r.timings.planes_ms,
              r.timings.patches_ms, r.timings.features_ms);
  return 0;
}

const CommandRegistrar kRegistrar(
    "inspect", "Writes PNGs of the front end on one KITTI frame: superpixels, planes, patch graph",
    [](CLI::App* sub) {
      auto opt = std::make_shared<Options>();
      sub->add_option("--data", opt->data, "KITTI root holding sequences/ (default: ../shared/data/semantickitti-mini)");
      sub->add_option("--sequence", opt->sequence, "sequence, e.g. 00")->required();
      sub->add_option("--frame", opt->frame, "frame file stem, e.g. 000000")->required();
      sub->add_option("--out", opt->out, "output folder for the PNGs")->required();
      opt->settings.AddOptions(sub);
      return [opt] { return Run(*opt); };
    });

}  // namespace
}  // namespace ul::app

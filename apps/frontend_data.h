// apps/frontend_data.h
// Shared by `inspect` and `bench frontend`: finds the KITTI frames under a data root, loads
// one scene with its sequence's calibration and poses, and takes the front end's settings from
// a training config or a model.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "apps/command_registry.h"
#include "engine/frontend/frontend.h"
#include "engine/io/kitti.h"
#include "engine/learn/config.h"
#include "engine/learn/model_file.h"

namespace ul::app {

/// The default data root: ../shared/data/semantickitti-mini next to the source tree.
inline std::string DefaultKittiRoot() {
  namespace fs = std::filesystem;
  const fs::path local = fs::path(UL_SOURCE_DIR) / ".." / "shared" / "data" / "semantickitti-mini";
  std::error_code ec;
  if (fs::is_directory(local, ec)) return fs::weakly_canonical(local).string();
  return "/work/shared/data/semantickitti-mini";
}

/// Where the front end's settings come from: a training config's superpixels / planes /
/// patches sections, or the settings a model was trained with; the defaults when neither.
struct FrontendSettingsSource {
  std::string config, model;

  void AddOptions(CLI::App* sub) {
    sub->add_option("--config", config,
                    "front-end settings from a training config JSON (its superpixels, planes and "
                    "patches sections; engine/learn/config.h)");
    sub->add_option("--model", model, "front-end settings a model was trained with");
  }
  /// Throws CommandError for both given, or a config or model that does not load.
  frontend::FrontendConfig Load() const {
    if (!config.empty() && !model.empty()) throw CommandError{"give --config or --model, not both"};
    if (!config.empty()) {
      auto c = learn::LoadLearnConfig(config);
      if (!c.ok()) throw CommandError{c.status().message()};
      return c->frontend;
    }
    if (!model.empty()) {
      auto m = learn::LoadModel(model);
      if (!m.ok()) throw CommandError{m.status().message()};
      return m->config.frontend;
    }
    return {};
  }
};

struct FrameRef {
  std::string sequence, frame;
  size_t index = 0;  ///< frame number (poses.txt row)
};

/// Every frame with an image_2 png under root/sequences/*, sorted. Throws CommandError when the
/// root has no sequences folder.
inline std::vector<FrameRef> ListKittiFrames(const std::filesystem::path& root) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(root / "sequences", ec)) {
    throw CommandError{"'" + root.string() + "' has no sequences/ folder (expected the KITTI layout)"};
  }
  std::vector<FrameRef> frames;
  for (const auto& seq : fs::directory_iterator(root / "sequences")) {
    if (!fs::is_directory(seq.path() / "image_2", ec)) continue;
    for (const auto& img : fs::directory_iterator(seq.path() / "image_2")) {
      if (img.path().extension() != ".png") continue;
      FrameRef f;
      f.sequence = seq.path().filename().string();
      f.frame = img.path().stem().string();
      try {
        f.index = std::stoul(f.frame);
      } catch (...) {
        continue;
      }
      frames.push_back(f);
    }
  }
  std::sort(frames.begin(), frames.end(), [](const FrameRef& a, const FrameRef& b) {
    return a.sequence != b.sequence ? a.sequence < b.sequence : a.frame < b.frame;
  });
  return frames;
}

/// Loads one frame; throws CommandError naming the file on failure.
inline io::Scene LoadKittiFrame(const std::filesystem::path& root, const std::string& sequence,
                                const std::string& frame, size_t index) {
  const auto seq_dir = root / "sequences" / sequence;
  auto calib = io::LoadCalibration(seq_dir / "calib.txt");
  if (!calib.ok()) throw CommandError{calib.status().ToString()};
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  if (std::filesystem::exists(seq_dir / "poses.txt")) {
    auto poses = io::LoadPoses(seq_dir / "poses.txt");
    if (!poses.ok()) throw CommandError{poses.status().ToString()};
    if (index < poses->size()) pose = (*poses)[index];
  }
  auto scene = io::LoadScene(seq_dir, frame, index, *calib, pose);
  if (!scene.ok()) throw CommandError{scene.status().ToString()};
  return std::move(scene).value();
}

}  // namespace ul::app

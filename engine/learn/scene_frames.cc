// engine/learn/scene_frames.cc
// Front end -> learner arrays, and the parallel front-end pass over training frames.
#include "engine/learn/scene_frames.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <mutex>

namespace ul::learn {

Result<TrainingFrame> FrameFromFrontend(const io::Scene& scene, const io::CameraView& view,
                                        const frontend::FrontendResult& fe) {
  const auto& patches = fe.patches.patches;
  const size_t dim = frontend::kFeatureDim;
  if (fe.features.size() != fe.feature_point.size() * dim ||
      fe.patches.patch_of_point.size() != view.size()) {
    return Status(ErrorCode::kInvalidArgument, "FrameFromFrontend: " + scene.sequence + "/" + scene.frame +
                                                   ": feature rows, points and patch indices disagree");
  }
  TrainingFrame f;
  f.feature_dim = static_cast<uint32_t>(dim);
  f.features = fe.features;
  f.point_patch.resize(fe.feature_point.size());
  for (size_t r = 0; r < fe.feature_point.size(); ++r) {
    const uint32_t i = fe.feature_point[r];
    const int32_t p = i < view.size() ? fe.patches.patch_of_point[i] : -1;
    f.point_patch[r] = p >= 0 && static_cast<size_t>(p) < patches.size() ? static_cast<uint32_t>(p) : kNoPatch;
  }
  f.patch_raw_labels.resize(patches.size());
  if (!scene.labels.empty()) {
    for (size_t p = 0; p < patches.size(); ++p) {
      for (uint32_t i : patches[p].points) {
        if (i < view.size() && view.point[i] < scene.labels.size()) {
          f.patch_raw_labels[p].push_back(scene.labels[view.point[i]]);
        }
      }
    }
  }
  for (const auto& [a, b] : fe.patches.edges) {
    f.patch_edges.emplace_back(static_cast<uint32_t>(a), static_cast<uint32_t>(b));
  }
  return f;
}

Result<std::vector<TrainingFrame>> RunFrontendOnFrames(const std::vector<FrameRef>& frames,
                                                       const frontend::FrontendConfig& config, int max_threads,
                                                       bool require_labels, const ProgressFn& progress,
                                                       const FeatureSpillPolicy& spill) {
  std::vector<TrainingFrame> out(frames.size());
  FeatureSpill spilled_features(spill);
  std::vector<Status> status(frames.size());
  std::mutex progress_mutex;
  size_t done = 0;
  tbb::task_arena arena(max_threads > 0 ? max_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, frames.size(), [&](size_t i) {
      const FrameRef& ref = frames[i];
      auto scene = ref.sequence->LoadFrame(ref.index);
      if (!scene.ok()) {
        status[i] = Status(scene.status().code(), ref.name() + ": " + scene.status().message());
        return;
      }
      if (require_labels && scene->labels.empty()) {
        status[i] = Status(ErrorCode::kNotFound, ref.name() + ": no ground-truth labels (" +
                                                     ref.sequence->LabelPath(ref.index).string() + ")");
        return;
      }
      io::CameraView view;
      auto fe = frontend::RunFrontend(*scene, config, &view);
      if (!fe.ok()) {
        status[i] = Status(fe.status().code(), ref.name() + ": front end: " + fe.status().message());
        return;
      }
      auto frame = FrameFromFrontend(*scene, view, *fe);
      if (!frame.ok()) {
        status[i] = frame.status();
        return;
      }
      out[i] = std::move(*frame);
      if (const Status s = spilled_features.Offer(&out[i]); !s.ok()) {
        status[i] = Status(s.code(), ref.name() + ": " + s.message());
        return;
      }
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        ++done;
        progress("front end " + std::to_string(done) + "/" + std::to_string(frames.size()) + ": " + ref.name() +
                 " (" + std::to_string(out[i].num_points()) + " points, " + std::to_string(out[i].num_patches()) +
                 " patches)");
      }
    });
  });
  for (const Status& s : status) {
    if (!s.ok()) return s;
  }
  UL_RETURN_IF_ERROR(spilled_features.Finish());
  if (progress && spilled_features.spilled_bytes() > 0) {
    progress("front end: " + std::to_string(spilled_features.spilled_bytes() >> 20) +
             " MiB of features in a mapped scratch file");
  }
  return out;
}

}  // namespace ul::learn

// engine/learn/scene_frames.h
// Bridges the front end (engine/frontend, SPEC section 2 steps 1-4) to learning: a KITTI scene's
// patches, features and ground truth as a TrainingFrame, and the front end run over many frames
// of a dataset in parallel for `urbanlabel train`.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "engine/frontend/frontend.h"
#include "engine/io/dataset.h"
#include "engine/io/kitti.h"
#include "engine/learn/feature_spill.h"
#include "engine/learn/training.h"
#include "engine/status.h"

namespace ul::learn {

/// The front end's output in the learner's plain arrays: feature row r is view point
/// fe.feature_point[r], in patch fe.patches.patch_of_point[that point]; patch p's raw labels are
/// scene.labels of its points (empty when the scene has no labels); edges as given.
/// kInvalidArgument when the arrays disagree (a front-end bug, named).
Result<TrainingFrame> FrameFromFrontend(const io::Scene& scene, const io::CameraView& view,
                                        const frontend::FrontendResult& fe);

/// One frame to process: sequence (in the dataset) and frame position in it.
struct FrameRef {
  const io::Sequence* sequence = nullptr;
  size_t index = 0;
  std::string name() const { return sequence->name() + "/" + sequence->frame_id(index); }
};

/// Loads each frame, runs the front end and converts it, in parallel on `max_threads` threads
/// (0: all cores; TBB task arena); the output keeps the order of `frames`. `require_labels`:
/// a frame without a .label file is an error (training needs ground truth). `progress` is
/// called once per finished frame (serialised). Once the frames' features held exceed
/// `spill.budget_bytes`, each further frame's features go to a scratch file, mapped when all
/// are done (engine/learn/feature_spill.h; read any frame's through feature_values()). The
/// first error (in frame order) is returned, naming the frame; a scratch-file failure names
/// the scratch directory.
Result<std::vector<TrainingFrame>> RunFrontendOnFrames(const std::vector<FrameRef>& frames,
                                                       const frontend::FrontendConfig& config, int max_threads,
                                                       bool require_labels, const ProgressFn& progress = {},
                                                       const FeatureSpillPolicy& spill = {});

}  // namespace ul::learn

// engine/learn/frame_classification.h
// The classification stage of one frame as `label` runs it (SPEC section 2 steps 4-6, section
// 3; paper eqs. 1, 4, 11): standardised features to words, a bag of words per patch, the class
// posterior per patch, into one flat array. The same posteriors as ClassifyFrame()
// (engine/learn/training.h, the reference path), with the standardisation fused into the word
// look-up and no allocation per patch.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/learn/classifier.h"
#include "engine/learn/model_file.h"
#include "engine/status.h"

namespace ul::learn {

/// Reusable per-thread buffers of ClassifyFramePosteriors (kept between frames).
struct FrameClassificationScratch {
  std::vector<uint32_t> words;  ///< per row: its word
  std::vector<std::span<const uint32_t>> bags;  ///< the patches with points: their words
  std::vector<uint32_t> bag_patch;              ///< and their patch indices
  std::vector<double> bag_posteriors;           ///< and their posteriors, a row each
};

/// posteriors (resized to num_patches x K, row-major): patch p's class posterior, all zero for a
/// patch without points; bit-identical to ClassifyFrame(...).posteriors[p]. `features` are raw
/// (num_points x the model's dimension), `point_patch[i]` the patch of row i or >= num_patches
/// (kNoPatch) for none. kInvalidArgument when the sizes disagree; the classifier's errors pass
/// through. Cost: the word look-up (CentreGraph::Assign), the bags of words
/// (ObservationsFromPointWords), and one ExemplarClassifier::PosteriorInto per patch.
Status ClassifyFramePosteriors(const TrainedModel& model, const ExemplarClassifier& classifier,
                               std::span<const float> features, std::span<const uint32_t> point_patch,
                               size_t num_patches, std::vector<double>* posteriors,
                               FrameClassificationScratch* scratch);

}  // namespace ul::learn

// engine/learn/frame_classification.cc
// One frame's words, bags and posteriors with buffers reused between frames (SPEC sections 2-3).
#include "engine/learn/frame_classification.h"

#include <string>

#include "engine/learn/observations.h"

namespace ul::learn {

Status ClassifyFramePosteriors(const TrainedModel& model, const ExemplarClassifier& classifier,
                               std::span<const float> features, std::span<const uint32_t> point_patch,
                               size_t num_patches, std::vector<double>* posteriors,
                               FrameClassificationScratch* scratch) {
  const size_t d = model.standardiser.dim();
  if (d == 0 || features.size() != point_patch.size() * d) {
    return Status(ErrorCode::kInvalidArgument, "ClassifyFramePosteriors: " + std::to_string(features.size()) +
                                                   " feature values for " + std::to_string(point_patch.size()) +
                                                   " points of the model's dimension " + std::to_string(d));
  }
  const size_t n = point_patch.size();
  const size_t K = classifier.num_classes();
  FrameClassificationScratch& s = *scratch;
  s.words.resize(n);
  model.quantiser.AssignStandardised(features.data(), n, model.standardiser, s.words.data());
  const Observations observations = ObservationsFromPointWords(
      s.words, point_patch, num_patches, static_cast<uint32_t>(model.vocabulary.size()));
  posteriors->assign(num_patches * K, 0.0);
  for (size_t p = 0; p < num_patches; ++p) {
    if (observations.row(p).empty()) continue;
    UL_RETURN_IF_ERROR(
        classifier.PosteriorInto(observations.row(p), std::span<double>(posteriors->data() + p * K, K)));
  }
  return Status::Ok();
}

}  // namespace ul::learn

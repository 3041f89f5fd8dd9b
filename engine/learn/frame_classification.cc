// engine/learn/frame_classification.cc
// One frame's words, bags and posteriors with buffers reused between frames (SPEC sections 2-3).
#include "engine/learn/frame_classification.h"

#include <algorithm>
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
  // The patches with points, classified in passes of several (ExemplarClassifier::PosteriorsInto).
  s.bags.clear();
  s.bag_patch.clear();
  for (size_t p = 0; p < num_patches; ++p) {
    if (observations.row(p).empty()) continue;
    s.bags.push_back(observations.row(p));
    s.bag_patch.push_back(static_cast<uint32_t>(p));
  }
  s.bag_posteriors.resize(s.bags.size() * K);
  UL_RETURN_IF_ERROR(classifier.PosteriorsInto(s.bags, s.bag_posteriors));
  for (size_t b = 0; b < s.bags.size(); ++b) {
    std::copy_n(s.bag_posteriors.data() + b * K, K, posteriors->data() + size_t{s.bag_patch[b]} * K);
  }
  return Status::Ok();
}

}  // namespace ul::learn

// engine/learn/frame_classification.cc
// One frame's words, bags and posteriors without per-patch allocations (SPEC sections 2-3).
#include "engine/learn/frame_classification.h"

#include <algorithm>
#include <string>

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
  // Rows grouped by patch (counting sort), then each patch's distinct words, sorted: the
  // observation of SPEC step 6, as ObservationsFromPointWords builds it.
  s.patch_start.assign(num_patches + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    if (point_patch[i] < num_patches) ++s.patch_start[point_patch[i] + 1];
  }
  for (size_t p = 0; p < num_patches; ++p) s.patch_start[p + 1] += s.patch_start[p];
  s.grouped.resize(s.patch_start[num_patches]);
  s.bag.assign(s.patch_start.begin(), s.patch_start.end() - 1);  // fill cursors, reused below
  for (size_t i = 0; i < n; ++i) {
    if (point_patch[i] < num_patches) s.grouped[s.bag[point_patch[i]]++] = s.words[i];
  }
  s.last_patch.assign(model.vocabulary.size(), UINT32_MAX);
  posteriors->assign(num_patches * K, 0.0);
  for (size_t p = 0; p < num_patches; ++p) {
    s.bag.clear();
    for (uint32_t r = s.patch_start[p]; r < s.patch_start[p + 1]; ++r) {
      const uint32_t w = s.grouped[r];
      if (s.last_patch[w] != p) {
        s.last_patch[w] = static_cast<uint32_t>(p);
        s.bag.push_back(w);
      }
    }
    if (s.bag.empty()) continue;
    std::sort(s.bag.begin(), s.bag.end());
    UL_RETURN_IF_ERROR(classifier.PosteriorInto(s.bag, std::span<double>(posteriors->data() + p * K, K)));
  }
  return Status::Ok();
}

}  // namespace ul::learn

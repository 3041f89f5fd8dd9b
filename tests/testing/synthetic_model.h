// tests/testing/synthetic_model.h
// A small model for tests that label: the front end over every frame of one sequence (a
// synthetic city's, usually) and training with the paper7 classes at tau = 3, serialised.
#pragma once

#include <string>
#include <vector>

#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"
#include "engine/status.h"

namespace ul::testing {

/// Every frame of `seq`, in order.
inline std::vector<learn::FrameRef> AllFrames(const io::Sequence& seq) {
  std::vector<learn::FrameRef> refs;
  for (size_t i = 0; i < seq.size(); ++i) refs.push_back({&seq, i});
  return refs;
}

/// The model file bytes of a model trained on every frame of `seq` (ground truth required).
inline Result<std::string> TrainModelBytes(const io::Sequence& seq) {
  UL_ASSIGN_OR_RETURN(const auto frames, learn::RunFrontendOnFrames(AllFrames(seq),
                                                                    frontend::FrontendConfig{}, 0,
                                                                    /*require_labels=*/true));
  UL_ASSIGN_OR_RETURN(const io::ClassMap class_map, io::ClassMap::Load("paper7"));
  learn::LearnConfig config;
  config.vocabulary.tau = 3.0f;
  UL_ASSIGN_OR_RETURN(const auto trained, learn::Train(frames, class_map, config));
  return learn::SerializeModel(trained.model);
}

}  // namespace ul::testing

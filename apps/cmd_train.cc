// apps/cmd_train.cc
// `urbanlabel train`: runs the front end on every frame of the training sequences (in
// parallel), learns vocabulary, quantiser, Chow-Liu tree, exemplars, priors and the MRF's
// spatial counts (engine/learn/training.h), and writes one model file.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/learn/config.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"

namespace ul::app {
namespace {

struct TrainArgs {
  std::string data = DefaultKittiRoot();
  std::vector<std::string> sequences;
  std::string classmap = "semantickitti";
  std::string out;
  std::string config;
  int threads = 0;
  bool quiet = false;
};

void Progress(const TrainArgs& args, std::string_view msg) {
  if (!args.quiet) std::fprintf(stderr, "[train] %.*s\n", static_cast<int>(msg.size()), msg.data());
}

int RunTrain(const TrainArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  learn::LearnConfig config;
  if (!args.config.empty()) {
    auto c = learn::LoadLearnConfig(args.config);
    if (!c.ok()) throw CommandError{c.status().message()};
    config = std::move(*c);
  }
  auto class_map = io::ClassMap::Load(args.classmap);
  if (!class_map.ok()) throw CommandError{class_map.status().message()};
  auto dataset = io::Dataset::Open(args.data, args.sequences);
  if (!dataset.ok()) throw CommandError{dataset.status().message()};
  std::vector<learn::FrameRef> refs;
  for (const auto& seq : dataset->sequences()) {
    for (size_t i = 0; i < seq.size(); ++i) refs.push_back({&seq, i});
  }
  if (refs.empty()) throw CommandError{"no frames in the training sequences under '" + args.data + "'"};
  const auto progress = [&](std::string_view m) { Progress(args, m); };
  auto frames = learn::RunFrontendOnFrames(refs, config.frontend, args.threads,
                                           /*require_labels=*/true, progress);
  if (!frames.ok()) throw CommandError{frames.status().message()};
  const double frontend_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  auto trained = learn::Train(*frames, *class_map, config, progress);
  if (!trained.ok()) throw CommandError{trained.status().message()};
  if (const Status s = learn::SaveModel(trained->model, args.out); !s.ok()) throw CommandError{s.message()};
  std::printf("model: %s\nfront end: %zu frames in %.2f s\n%s", args.out.c_str(), frames->size(), frontend_s,
              trained->summary.ToString(trained->model.class_names).c_str());
  return 0;
}

const CommandRegistrar kTrain{
    "train", "Learn a model (vocabulary, Chow-Liu tree, exemplars, MRF counts) from labelled drives",
    [](CLI::App* sub) {
      auto args = std::make_shared<TrainArgs>();
      sub->add_option("--data", args->data, "KITTI-layout root (holds sequences/)")->capture_default_str();
      sub->add_option("--sequences", args->sequences, "Training sequences, e.g. 00 02")->required();
      sub->add_option("--classmap", args->classmap, "Class map name (data/classmaps) or JSON file")
          ->capture_default_str();
      sub->add_option("--out", args->out, "Model file to write (.ulm)")->required();
      sub->add_option("--config", args->config,
                      "Learning config JSON (engine/learn/config.h documents every key and default)");
      sub->add_option("--threads", args->threads, "Front-end threads (0: all cores)")->capture_default_str();
      sub->add_flag("--quiet", args->quiet, "No progress messages");
      return std::function<int()>([args] { return RunTrain(*args); });
    }};

}  // namespace
}  // namespace ul::app

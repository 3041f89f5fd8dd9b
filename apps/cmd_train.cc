// apps/cmd_train.cc
// `urbanlabel train`: runs the front end on every frame of the training sequences (in
// parallel), learns vocabulary, quantiser, Chow-Liu tree, exemplars, priors and the MRF's
// spatial counts (engine/learn/training.h), and writes one model file. With --extend, adds the
// sequences' labelled patches to an existing model instead (learn::ExtendModel).
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/label/pairwise_tuning.h"
#include "engine/learn/config.h"
#include "engine/learn/model_file.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"

namespace ul::app {
namespace {

struct TrainArgs {
  std::string data = DefaultKittiRoot();
  std::vector<std::string> sequences;
  std::string classmap;  // empty: semantickitti, or with --extend the model's
  std::string out;
  std::string config;
  std::string extend;  // a model to add the sequences' exemplars to
  int threads = 0;
  std::string spill_features = "auto";
  bool quiet = false;
};

void Progress(const TrainArgs& args, std::string_view msg) {
  if (!args.quiet) std::fprintf(stderr, "[train] %.*s\n", static_cast<int>(msg.size()), msg.data());
}

// The training sequences' frames through the front end with `frontend` settings.
// Before the front end (minutes on a long drive): a class map that claims none of the first
// frames' labelled points is the wrong one (a synthetic city's paper7 ids under the default
// semantickitti), and training would end in "no exemplars".
void CheckClassMapClaimsLabels(const io::Dataset& dataset, const io::ClassMap& class_map) {
  std::vector<std::filesystem::path> first_labels;
  for (const auto& seq : dataset.sequences()) {
    if (seq.size() > 0 && first_labels.size() < 8) first_labels.push_back(seq.LabelPath(0));
  }
  if (const auto mismatch = io::ClassMapMismatch(class_map, first_labels)) throw CommandError{*mismatch};
}

std::vector<learn::TrainingFrame> TrainingFrames(const TrainArgs& args, const io::ClassMap& class_map,
                                                 const frontend::FrontendConfig& frontend, double* seconds) {
  const auto start = std::chrono::steady_clock::now();
  auto dataset = io::Dataset::Open(args.data, args.sequences);
  if (!dataset.ok()) throw CommandError{dataset.status().message()};
  CheckClassMapClaimsLabels(*dataset, class_map);
  std::vector<learn::FrameRef> refs;
  for (const auto& seq : dataset->sequences()) {
    for (size_t i = 0; i < seq.size(); ++i) refs.push_back({&seq, i});
  }
  if (refs.empty()) throw CommandError{"no frames in the training sequences under '" + args.data + "'"};
  auto spill = learn::FeatureSpillPolicy::FromMode(args.spill_features);
  if (!spill.ok()) throw CommandError{spill.status().message()};
  auto frames = learn::RunFrontendOnFrames(refs, frontend, args.threads, /*require_labels=*/true,
                                           [&](std::string_view m) { Progress(args, m); }, *spill);
  if (!frames.ok()) throw CommandError{frames.status().message()};
  *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return std::move(*frames);
}

io::ClassMap LoadClassMap(const std::string& name) {
  auto class_map = io::ClassMap::Load(name);
  if (!class_map.ok()) throw CommandError{class_map.status().message()};
  return std::move(*class_map);
}

int RunExtend(const TrainArgs& args) {
  auto base = learn::LoadModel(args.extend);
  if (!base.ok()) throw CommandError{base.status().message()};
  const io::ClassMap class_map = LoadClassMap(args.classmap.empty() ? base->class_map_name : args.classmap);
  if (const Status s = learn::CheckExtendable(*base, class_map); !s.ok()) {
    throw CommandError{"extending " + args.extend + ": " + s.message()};
  }
  double frontend_s = 0.0;
  const auto frames = TrainingFrames(args, class_map, base->config.frontend, &frontend_s);
  auto extended = learn::ExtendModel(std::move(*base), frames, class_map,
                                     [&](std::string_view m) { Progress(args, m); });
  if (!extended.ok()) throw CommandError{"extending " + args.extend + ": " + extended.status().message()};
  if (const Status s = learn::SaveModel(extended->model, args.out); !s.ok()) throw CommandError{s.message()};
  std::printf("model: %s (%s extended by %zu frames)\nfront end: %zu frames in %.2f s\n%s", args.out.c_str(),
              args.extend.c_str(), frames.size(), frames.size(), frontend_s,
              extended->summary.ToString(extended->model.class_names).c_str());
  // The tuned MRF weights belong to the model they were chosen for; label reads <out>.mrf.json.
  const std::filesystem::path weights = label::PairwiseWeightsPath(args.extend);
  const std::filesystem::path out_weights = label::PairwiseWeightsPath(args.out);
  if (std::filesystem::exists(weights) && weights != out_weights) {
    std::printf("note: %s (the MRF weights tuned for %s) is not carried over; run `urbanlabel tune --model %s` "
                "or copy it to %s\n",
                weights.c_str(), args.extend.c_str(), args.out.c_str(), out_weights.c_str());
  }
  return 0;
}

int RunTrain(const TrainArgs& args) {
  if (!args.extend.empty()) return RunExtend(args);
  learn::LearnConfig config;
  if (!args.config.empty()) {
    auto c = learn::LoadLearnConfig(args.config);
    if (!c.ok()) throw CommandError{c.status().message()};
    config = std::move(*c);
  }
  const io::ClassMap class_map = LoadClassMap(args.classmap.empty() ? "semantickitti" : args.classmap);
  double frontend_s = 0.0;
  const auto frames = TrainingFrames(args, class_map, config.frontend, &frontend_s);
  auto trained = learn::Train(frames, class_map, config, [&](std::string_view m) { Progress(args, m); });
  if (!trained.ok()) throw CommandError{trained.status().message()};
  if (const Status s = learn::SaveModel(trained->model, args.out); !s.ok()) throw CommandError{s.message()};
  std::printf("model: %s\nfront end: %zu frames in %.2f s\n%s", args.out.c_str(), frames.size(), frontend_s,
              trained->summary.ToString(trained->model.class_names).c_str());
  return 0;
}

const CommandRegistrar kTrain{
    "train",
    "Learn a model (vocabulary, Chow-Liu tree, exemplars, MRF counts) from labelled drives, or add drives to one "
    "(--extend)",
    [](CLI::App* sub) {
      auto args = std::make_shared<TrainArgs>();
      sub->add_option("--data", args->data, "KITTI-layout root (holds sequences/)")->capture_default_str();
      sub->add_option("--sequences", args->sequences, "Training sequences, e.g. 00 02")->required();
      sub->add_option("--classmap", args->classmap,
                      "Class map name (data/classmaps) or JSON file (default: semantickitti; with --extend the "
                      "model's)");
      sub->add_option("--out", args->out, "Model file to write (.ulm)")->required();
      auto* config = sub->add_option("--config", args->config,
                                     "Learning config JSON (engine/learn/config.h documents every key and default)");
      sub->add_option("--extend", args->extend,
                      "Add the sequences' labelled patches to this model as exemplars, with its vocabulary, tree, "
                      "front-end settings and class map (priors and spatial counts updated) instead of learning anew")
          ->excludes(config);
      sub->add_option("--threads", args->threads, "Front-end threads (0: all cores)")->capture_default_str();
      sub->add_option("--spill-features", args->spill_features, learn::kFeatureSpillModeHelp)
          ->check(CLI::IsMember(learn::FeatureSpillPolicy::ModeNames()))
          ->capture_default_str();
      sub->add_flag("--quiet", args->quiet, "No progress messages");
      return std::function<int()>([args] { return RunTrain(*args); });
    }};

}  // namespace
}  // namespace ul::app

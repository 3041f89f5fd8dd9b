// apps/cmd_classify.cc
// `urbanlabel classify`: per-patch class posteriors of one frame with a trained model, by the
// reference path (front end, quantiser, exemplar classifier; no MRF), as JSON for debugging.
#include <CLI/CLI.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>

#include "apps/command_registry.h"
#include "apps/frontend_data.h"
#include "engine/io/atomic_file.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/learn/model_file.h"
#include "engine/learn/patch_labels.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/training.h"

namespace ul::app {
namespace {

struct ClassifyArgs {
  std::string model;
  std::string data = DefaultKittiRoot();
  std::string sequence;
  std::string frame;
  std::string out;
};

int RunClassify(const ClassifyArgs& args) {
  auto model = learn::LoadModel(args.model);
  if (!model.ok()) throw CommandError{model.status().message()};
  auto dataset = io::Dataset::Open(args.data, std::vector<std::string>{args.sequence});
  if (!dataset.ok()) throw CommandError{dataset.status().message()};
  const io::Sequence& seq = dataset->sequences().front();
  const auto index = seq.Find(args.frame);
  if (!index) throw CommandError{"sequence " + args.sequence + " has no frame '" + args.frame + "'"};
  auto frames = learn::RunFrontendOnFrames({{&seq, *index}}, model->config.frontend, 1, false);
  if (!frames.ok()) throw CommandError{frames.status().message()};
  const learn::TrainingFrame& f = frames->front();
  auto classifier = learn::MakeClassifier(*model);
  if (!classifier.ok()) throw CommandError{classifier.status().message()};
  auto out = learn::ClassifyFrame(*model, *classifier, f.feature_values(), f.point_patch, f.num_patches());
  if (!out.ok()) throw CommandError{out.status().message()};

  // Ground truth, when the frame has labels and the model's class map is available.
  std::optional<io::ClassMap> class_map;
  if (auto m = io::ClassMap::Load(model->class_map_name); m.ok()) class_map = std::move(*m);

  nlohmann::json doc;
  doc["model"] = args.model;
  doc["sequence"] = args.sequence;
  doc["frame"] = args.frame;
  doc["classes"] = model->class_names;
  doc["kernel"] = kernels::LikelihoodKernelName(model->config.classifier.kernel);
  nlohmann::json patches = nlohmann::json::array();
  for (size_t p = 0; p < f.num_patches(); ++p) {
    const auto& post = out->posteriors[p];
    nlohmann::json j;
    j["patch"] = p;
    j["points"] = f.patch_raw_labels[p].size();
    j["words"] = out->observations.row(p).size();
    const auto best = std::max_element(post.begin(), post.end()) - post.begin();
    j["label"] = out->observations.row(p).empty() ? nlohmann::json() : nlohmann::json(model->class_names[best]);
    j["posterior"] = post;
    if (class_map && !f.patch_raw_labels[p].empty()) {
      const learn::PatchLabel truth = learn::LabelPatch(f.patch_raw_labels[p], *class_map);
      j["truth"] = truth.majority < 0 ? nlohmann::json() : nlohmann::json(model->class_names[truth.majority]);
      j["purity"] = truth.purity;
    }
    patches.push_back(std::move(j));
  }
  doc["patches"] = std::move(patches);
  const std::string text = doc.dump(1) + "\n";
  if (args.out.empty()) {
    std::fwrite(text.data(), 1, text.size(), stdout);
  } else if (const Status s = io::WriteFileAtomic(args.out, text); !s.ok()) {
    throw CommandError{s.message()};
  }
  return 0;
}

const CommandRegistrar kClassify{
    "classify", "Per-patch class posteriors of one frame (JSON; the reference path, no MRF)", [](CLI::App* sub) {
      auto args = std::make_shared<ClassifyArgs>();
      sub->add_option("--model", args->model, "Model file from `urbanlabel train`")->required();
      sub->add_option("--data", args->data, "KITTI-layout root (holds sequences/)")->capture_default_str();
      sub->add_option("--sequence", args->sequence, "Sequence, e.g. 02")->required();
      sub->add_option("--frame", args->frame, "Frame id, e.g. 000003")->required();
      sub->add_option("--out", args->out, "JSON file to write (default: stdout)");
      return std::function<int()>([args] { return RunClassify(*args); });
    }};

}  // namespace
}  // namespace ul::app

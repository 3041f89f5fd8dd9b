// apps/cmd_export.cc
// `urbanlabel export --model M --out DIR`: a trained model's vocabulary, Chow-Liu tree,
// exemplar word sets, priors and MRF counts as .npy files plus manifest.json (engine/learn/export.h).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "apps/command_registry.h"
#include "engine/learn/export.h"

namespace ul::app {
namespace {

struct ExportArgs {
  std::string model;
  std::string out;
};

const CommandRegistrar kExport{
    "export", "Write a model's tables as numpy .npy files and a JSON manifest", [](CLI::App* sub) {
      auto args = std::make_shared<ExportArgs>();
      sub->add_option("--model", args->model, "Model file (.ulm) from `urbanlabel train`")->required();
      sub->add_option("--out", args->out, "Output folder (created if missing)")->required();
      return std::function<int()>([args] {
        auto model = learn::LoadModel(args->model);
        if (!model.ok()) throw CommandError{model.status().message()};
        if (const Status s = learn::ExportModel(*model, args->out); !s.ok()) throw CommandError{s.message()};
        std::printf("exported %zu words, %zu exemplars, %zu classes to %s (see manifest.json)\n",
                    model->vocabulary.size(), model->exemplar_model.exemplars.num_exemplars(),
                    model->class_names.size(), args->out.c_str());
        return 0;
      });
    }};

}  // namespace
}  // namespace ul::app

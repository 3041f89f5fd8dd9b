// apps/cmd_label.cc
// `urbanlabel label`: labels whole archives of drives (engine/label/labeller.h) with the front
// end, the exemplar classifier and the spatio-temporal MRF, in parallel, resumable.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "apps/command_registry.h"
#include "engine/label/labeller.h"

namespace ul::app {
namespace {

struct LabelArgs {
  std::string model, data, out, kernel, dump_mrf, progress = "auto", mode = "online";
  std::vector<std::string> sequences;
  int window = 3, history = 1, threads = 0,
      iterations = label::LabelConfig{}.trws.max_iterations;
  float lambda_s = label::LabelConfig{}.lambda_s, lambda_t = label::LabelConfig{}.lambda_t;
  bool overlays = false, resume = false;
};

int RunLabel(const LabelArgs& a) {
  learn::TrainedModel model = ValueOrThrow(learn::LoadModel(a.model));
  label::LabelConfig config;
  config.window = a.window;
  config.history = a.history;
  config.mode = *label::ParseWindowMode(a.mode);  // CLI11 checked the name
  config.lambda_s = a.lambda_s;
  config.lambda_t = a.lambda_t;
  config.kernel = a.kernel;
  config.overlays = a.overlays;
  config.dump_mrf_dir = a.dump_mrf;
  config.trws.max_iterations = a.iterations;
  const auto labeller = ValueOrThrow(label::Labeller::Create(std::move(model), config));

  label::LabelRunOptions run;
  if (!a.sequences.empty()) run.sequences = a.sequences;
  run.batch.out_dir = a.out;
  run.batch.threads = a.threads;
  run.batch.resume = a.resume;
  run.batch.progress = a.progress == "off"     ? pipeline::ProgressMode::kOff
                       : a.progress == "plain" ? pipeline::ProgressMode::kPlain
                       : a.progress == "terminal" ? pipeline::ProgressMode::kTerminal
                                                  : pipeline::ProgressMode::kAuto;
  const auto summary = ValueOrThrow(label::LabelDataset(*labeller, a.data, run));
  std::printf("label: %zu frames labelled, %zu skipped (already done), %zu failed, %.1f s -> %s\n",
              summary.processed, summary.skipped, summary.failed, summary.seconds,
              a.out.c_str());
  for (const auto& f : summary.failures) {
    std::fprintf(stderr, "urbanlabel: frame %s/%s failed (%s): %s\n", f.sequence.c_str(),
                 f.frame.c_str(), f.stage.c_str(), f.message.c_str());
  }
  if (!summary.all_ok()) {
    // Exit 3, not 1: the run completed and every other frame is labelled.
    std::fprintf(stderr, "urbanlabel: %zu frame(s) failed; see %s\n", summary.failed,
                 pipeline::FailuresPath(a.out).c_str());
    return 3;
  }
  return 0;
}

const CommandRegistrar kLabel{
    "label", "Label every frame of a KITTI-layout archive (per point, per patch, overlays)",
    [](CLI::App* sub) {
      auto a = std::make_shared<LabelArgs>();
      sub->add_option("--model", a->model, "Model file from `urbanlabel train`")->required();
      sub->add_option("--data", a->data, "KITTI-layout root (holds sequences/)")->required();
      sub->add_option("--sequences", a->sequences, "Sequences to label (default: all)")
          ->delimiter(',');
      sub->add_option("--out", a->out, "Output root (sequences/<seq>/labels, patches, overlays)")
          ->required();
      sub->add_option("--window", a->window, "Frames per joint MRF (W)")->capture_default_str();
      sub->add_option("--history", a->history, "Temporal edges to frames i-1..i-history")
          ->capture_default_str();
      sub->add_option("--mode", a->mode,
                      "online: label each frame from the W-1 frames before it (live use); batch: "
                      "centre the window (W/2 frames after it)")
          ->check(CLI::IsMember({"online", "batch"}))
          ->capture_default_str();
      sub->add_option("--threads", a->threads, "Worker threads (0: all cores)")->capture_default_str();
      sub->add_option("--iterations", a->iterations, "TRW-S iteration limit")->capture_default_str();
      sub->add_option("--lambda-s", a->lambda_s, "Weight of the spatial term")->capture_default_str();
      sub->add_option("--lambda-t", a->lambda_t, "Weight of the temporal term")->capture_default_str();
      sub->add_option("--kernel", a->kernel,
                      "Likelihood kernel: scalar_full, scalar_bailout, simd_full, simd_bailout, "
                      "sparse_exact (default: the model's)");
      sub->add_flag("--overlays", a->overlays, "Write PNG overlays coloured by class");
      sub->add_flag("--resume", a->resume, "Skip frames whose outputs are complete");
      sub->add_option("--dump-mrf", a->dump_mrf, "Write each window's MRF as a UAI file here");
      sub->add_option("--progress", a->progress, "auto, terminal, plain or off")
          ->check(CLI::IsMember({"auto", "terminal", "plain", "off"}))
          ->capture_default_str();
      return std::function<int()>([a] { return RunLabel(*a); });
    }};

}  // namespace
}  // namespace ul::app

// apps/cmd_label.cc
// `urbanlabel label`: labels whole archives of drives (engine/label/labeller.h) with the front
// end, the exemplar classifier and the spatio-temporal MRF, in parallel, resumable.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "apps/command_registry.h"
#include "engine/io/atomic_file.h"
#include "engine/label/labeller.h"
#include "engine/label/pairwise_tuning.h"

namespace ul::app {
namespace {

struct LabelArgs {
  std::string model, data, out, kernel, dump_mrf, progress = "auto", mode = "online", pairwise,
      temporal_term, patch_weight;
  std::vector<std::string> sequences;
  int window = 3, history = 1, threads = 0,
      iterations = label::LabelConfig{}.trws.max_iterations;
  float lambda_s = label::LabelConfig{}.lambda_s, lambda_t = label::LabelConfig{}.lambda_t;
  bool overlays = false, resume = false;
  CLI::Option* lambda_s_option = nullptr;  // given on the command line: overrides the file's
  CLI::Option* lambda_t_option = nullptr;
};

// The pairwise weights: the tuned ones beside the model (`urbanlabel tune`), or --pairwise's
// file, then any given on the command line; the built-in defaults where there is no file.
void ChoosePairwiseWeights(const LabelArgs& a, label::LabelConfig* config) {
  const std::string path =
      a.pairwise.empty() ? label::PairwiseWeightsPath(a.model).string() : a.pairwise;
  if (a.pairwise != "none") {
    const auto weights = ValueOrThrow(label::LoadPairwiseWeights(path));
    if (!weights && !a.pairwise.empty()) throw CommandError{"no weights file '" + path + "'"};
    if (weights) {
      config->lambda_s = weights->lambda_s;
      config->lambda_t = weights->lambda_t;
      config->temporal_term = weights->temporal_term;
      config->patch_weight = weights->patch_weight;
      std::fprintf(stderr, "label: pairwise weights from %s\n", path.c_str());
    }
  }
  if (a.lambda_s_option->count() > 0) config->lambda_s = a.lambda_s;
  if (a.lambda_t_option->count() > 0) config->lambda_t = a.lambda_t;
  if (!a.temporal_term.empty()) config->temporal_term = *mrf::ParseTemporalTerm(a.temporal_term);
  if (!a.patch_weight.empty()) config->patch_weight = *mrf::ParsePatchWeight(a.patch_weight);
  std::fprintf(stderr, "label: lambda_s %g, lambda_t %g, temporal term %s, patch weight %s\n",
               config->lambda_s, config->lambda_t, mrf::TemporalTermName(config->temporal_term),
               mrf::PatchWeightName(config->patch_weight));
}

int RunLabel(const LabelArgs& a) {
  uint64_t model_checksum = 0;  // the file's, for labelling.json; its bytes are freed before labelling
  learn::TrainedModel model = [&] {
    const std::string bytes = ValueOrThrow(io::ReadFile(a.model));
    model_checksum = learn::ModelFileChecksum(bytes);
    return ValueOrThrow(learn::ParseModel(bytes, a.model));
  }();
  label::LabelConfig config;
  config.window = a.window;
  config.history = a.history;
  config.mode = *label::ParseWindowMode(a.mode);  // CLI11 checked the name
  std::fprintf(stderr, "label: model %s (checksum %016llx), recorded with the settings in OUT/sequences/<seq>/labelling.json\n",
               a.model.c_str(), static_cast<unsigned long long>(model_checksum));
  ChoosePairwiseWeights(a, &config);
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
  run.model_path = a.model;
  run.model_checksum = model_checksum;
  run.batch.progress = a.progress == "off"     ? pipeline::ProgressMode::kOff
                       : a.progress == "plain" ? pipeline::ProgressMode::kPlain
                       : a.progress == "terminal" ? pipeline::ProgressMode::kTerminal
                                                  : pipeline::ProgressMode::kAuto;
  const auto summary = ValueOrThrow(label::LabelDataset(*labeller, a.data, run));
  std::printf("label: %zu frames labelled, %zu skipped (already done), %zu failed, %.1f s -> %s\n",
              summary.processed, summary.skipped, summary.failed, summary.seconds,
              a.out.c_str());
  if (summary.replaced > 0) {
    std::printf("label: %zu frame(s) had outputs made with another model or other settings (or by an urbanlabel "
                "before labelling.json): replaced\n",
                summary.replaced);
  }
  if (summary.coverage.points > 0) {
    // How unlike the training drives these are (learn::VocabularyCoverage): `train` printed the
    // same share for the model's own points.
    std::printf("label: coverage by the model's words: %s (sampled; the model's own training points: ~1-3%%)\n",
                summary.coverage.ToString().c_str());
    if (summary.coverage.MostlyBeyond()) {
      std::printf("label: note: most points are farther than tau from their word: these drives are unlike the "
                  "model's training drives, and its labels are less to be trusted\n");
    }
  }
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
      a->lambda_s_option =
          sub->add_option("--lambda-s", a->lambda_s,
                          "Weight of the spatial term (default: the weights file's, else this)")
              ->capture_default_str();
      a->lambda_t_option =
          sub->add_option("--lambda-t", a->lambda_t,
                          "Weight of the temporal term (default: the weights file's, else this)")
              ->capture_default_str();
      sub->add_option("--temporal-term", a->temporal_term,
                      "potts (the paper's), link_strength, link_overlap, confidence, agreement "
                      "or pull_cap (default: the weights file's, else potts)")
          ->check(CLI::IsMember(mrf::TemporalTermNames()));
      sub->add_option("--patch-weight", a->patch_weight,
                      "Weight each patch's unary by its size relative to the window's mean, and "
                      "each edge by its smaller end's weight: uniform (the paper's), log_points, "
                      "sqrt_points or points (default: the weights file's, else log_points)")
          ->check(CLI::IsMember(mrf::PatchWeightNames()));
      sub->add_option("--pairwise", a->pairwise,
                      "Weights file from `urbanlabel tune` (default: <model>.mrf.json when it "
                      "exists; 'none': ignore it)");
      sub->add_option("--kernel", a->kernel,
                      "Likelihood kernel: scalar_full, scalar_bailout, simd_full, simd_bailout, "
                      "sparse_exact (default: the model's)");
      sub->add_flag("--overlays", a->overlays, "Write PNG overlays coloured by class");
      sub->add_flag("--resume", a->resume,
                    "Skip frames whose outputs are complete and were made with this model and these settings "
                    "(sequences/<seq>/labelling.json); frames made otherwise are labelled again");
      sub->add_option("--dump-mrf", a->dump_mrf, "Write each window's MRF as a UAI file here");
      sub->add_option("--progress", a->progress, "auto, terminal, plain or off")
          ->check(CLI::IsMember({"auto", "terminal", "plain", "off"}))
          ->capture_default_str();
      return std::function<int()>([a] { return RunLabel(*a); });
    }};

}  // namespace
}  // namespace ul::app

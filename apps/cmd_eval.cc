// apps/cmd_eval.cc
// `urbanlabel eval`: scores a labeller's outputs against ground truth and prints the paper's
// Table 3 (per patch and per point, three stages, class-prior F0.5 of Fig. 9) and Table 4.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "engine/eval/evaluate.h"
#include "engine/eval/output_layout.h"
#include "engine/eval/patch_records.h"
#include "engine/eval/report.h"
#include "engine/eval/timings.h"
#include "engine/io/atomic_file.h"
#include "engine/io/classmap.h"

namespace ul::app {
namespace {

namespace fs = std::filesystem;

struct EvalArgs {
  std::string pred;
  std::string data;
  std::vector<std::string> sequences;
  std::string classmap = "semantickitti";
  std::string json;
  std::string plots;
  std::string csv;
  double min_purity = 0.5;
  int threads = 0;
};

// Exports every patch record file of the evaluated sequences as CSV under `dir`.
void ExportCsv(const EvalArgs& args, const io::ClassMap& classes) {
  std::vector<std::string> names;
  for (int c = 0; c < classes.num_classes(); ++c) names.push_back(classes.class_name(c));
  const fs::path seq_root = fs::path(args.pred) / "sequences";
  std::error_code ec;
  for (const auto& seq_entry : fs::directory_iterator(seq_root, ec)) {
    const std::string seq = seq_entry.path().filename().string();
    if (!args.sequences.empty() &&
        std::find(args.sequences.begin(), args.sequences.end(), seq) == args.sequences.end()) {
      continue;
    }
    for (const auto& entry : fs::directory_iterator(seq_entry.path() / "patches", ec)) {
      if (entry.path().extension() != ".patches") continue;
      const auto table = ValueOrThrow(eval::ReadPatchRecords(entry.path()));
      ThrowIfError(io::WriteFileAtomic(fs::path(args.csv) / seq / (entry.path().stem().string() + ".csv"),
                                eval::PatchRecordsToCsv(table, names)));
    }
  }
}

int RunEval(const EvalArgs& args) {
  const auto classes = ValueOrThrow(io::ClassMap::Load(args.classmap));
  eval::EvaluateOptions options;
  options.pred_dir = args.pred;
  options.data_root = args.data;
  options.sequences = args.sequences;
  options.min_purity = args.min_purity;
  options.max_threads = args.threads;
  const auto evaluation = ValueOrThrow(eval::Evaluate(options, classes));

  std::vector<eval::StageTimingRow> timings;
  const fs::path timings_path = eval::TimingsPath(args.pred);
  if (fs::exists(timings_path)) {
    timings = eval::SummariseTimings(ValueOrThrow(eval::ReadTimings(timings_path)));
  }
  std::fputs(eval::FormatReport(evaluation, classes, args.min_purity, timings).c_str(), stdout);
  if (!args.json.empty()) {
    ThrowIfError(io::WriteFileAtomic(args.json,
                              eval::ReportJson(evaluation, classes, args.min_purity, timings)));
    std::printf("\nJSON report: %s\n", args.json.c_str());
  }
  if (!args.plots.empty()) {
    const auto written = ValueOrThrow(eval::WriteEvalPlots(args.plots, evaluation, classes));
    std::printf("Plots (confusion matrices, F0.5 charts): %zu PNG files in %s\n", written.size(),
                args.plots.c_str());
  }
  if (!args.csv.empty()) {
    ExportCsv(args, classes);
    std::printf("Patch records as CSV: %s\n", args.csv.c_str());
  }
  return 0;
}

const CommandRegistrar kEval(
    "eval", "Score labelled outputs against ground truth (paper Tables 3 and 4)",
    [](CLI::App* sub) -> std::function<int()> {
      auto args = std::make_shared<EvalArgs>();
      sub->add_option("--pred", args->pred, "OUT folder of `urbanlabel label`")->required();
      sub->add_option("--data", args->data, "dataset ROOT with sequences/<seq>/labels")->required();
      sub->add_option("--sequences", args->sequences, "sequences to score (default: all in OUT)");
      sub->add_option("--classmap", args->classmap,
                      "class map: paper7, semantickitti or a JSON path")
          ->capture_default_str();
      sub->add_option("--json", args->json, "write the JSON report to this file");
      sub->add_option("--plots", args->plots, "write confusion-matrix PNGs into this folder");
      sub->add_option("--csv", args->csv, "export the patch records as CSV into this folder");
      sub->add_option("--min-purity", args->min_purity,
                      "minimum share of a patch's points in its majority class to score it")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 1.0));
      sub->add_option("--threads", args->threads, "worker threads (0: all cores)")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber);
      return [args] { return RunEval(*args); };
    });

}  // namespace
}  // namespace ul::app

// apps/cmd_eval.cc
// `urbanlabel eval`: scores a labeller's outputs against ground truth and prints the paper's
// Table 3 (per patch and per point, three stages, class-prior F0.5 of Fig. 9) and Table 4.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "engine/eval/evaluate.h"
#include "engine/eval/labelling_record.h"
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
  std::string classmap;  // empty: the predictions' (labelling.json), else semantickitti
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
  std::error_code ec;
  for (const std::string& seq : eval::OutputSequences(args.pred, args.sequences)) {
    for (const auto& entry : fs::directory_iterator(fs::path(args.pred) / "sequences" / seq / "patches", ec)) {
      if (entry.path().extension() != ".patches") continue;
      const auto table = ValueOrThrow(eval::ReadPatchRecords(entry.path()));
      ThrowIfError(io::WriteFileAtomic(fs::path(args.csv) / seq / (entry.path().stem().string() + ".csv"),
                                eval::PatchRecordsToCsv(table, names)));
    }
  }
}

// The records of the scored sequences that have one (OUT/sequences/<seq>/labelling.json).
std::vector<std::pair<std::string, eval::LabellingRecord>> LabellingRecords(const EvalArgs& args) {
  std::vector<std::pair<std::string, eval::LabellingRecord>> records;
  for (const std::string& seq : eval::OutputSequences(args.pred, args.sequences)) {
    if (auto record = ValueOrThrow(eval::ReadLabellingRecord(args.pred, seq))) records.emplace_back(seq, *record);
  }
  return records;
}

// --classmap, else the class map the predictions were made with, else semantickitti. A class
// map other than the predictions' would score their output ids as another class set's.
io::ClassMap ChooseClassMap(const EvalArgs& args,
                            const std::vector<std::pair<std::string, eval::LabellingRecord>>& records) {
  for (const auto& [seq, r] : records) {
    if (r.class_map != records.front().second.class_map) {
      throw CommandError{"the predictions of sequence " + records.front().first + " were made with class map '" +
                         records.front().second.class_map + "' and those of " + seq + " with '" + r.class_map +
                         "' (" + eval::LabellingRecordPath(args.pred, seq).string() + "): score them apart"};
    }
  }
  if (args.classmap.empty() && !records.empty()) {
    std::fprintf(stderr, "eval: class map '%s', the predictions' (%s)\n", records.front().second.class_map.c_str(),
                 eval::LabellingRecordPath(args.pred, records.front().first).c_str());
  }
  const std::string name =
      !args.classmap.empty() ? args.classmap : records.empty() ? "semantickitti" : records.front().second.class_map;
  io::ClassMap classes = ValueOrThrow(io::ClassMap::Load(name));
  if (!records.empty() && classes.name() != records.front().second.class_map) {
    throw CommandError{"the predictions were made with class map '" + records.front().second.class_map + "' (" +
                       eval::LabellingRecordPath(args.pred, records.front().first).string() +
                       "), not '" + classes.name() + "': leave out --classmap, or pass --classmap " +
                       records.front().second.class_map};
  }
  return classes;
}

int RunEval(const EvalArgs& args) {
  const auto records = LabellingRecords(args);
  const auto classes = ChooseClassMap(args, records);
  for (const auto& [seq, r] : records) std::printf("predictions of %s: %s\n", seq.c_str(), r.Summary().c_str());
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
    auto report = nlohmann::ordered_json::parse(eval::ReportJson(evaluation, classes, args.min_purity, timings));
    for (const auto& [seq, r] : records) {
      report["labellings"][seq] = nlohmann::ordered_json::parse(eval::LabellingRecordJson(r));
    }
    ThrowIfError(io::WriteFileAtomic(args.json, report.dump(2) + "\n"));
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
                      "class map: paper7, semantickitti or a JSON path (default: the one the predictions "
                      "were made with, from sequences/<seq>/labelling.json, else semantickitti)");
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

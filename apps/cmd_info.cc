// apps/cmd_info.cc
// `urbanlabel info <root>`: per-sequence summary of a KITTI-layout archive (data layer, SPEC
// section 1): frames, image size, points per scan, camera-view share, label histogram by class
// map, calibration sanity checks. Bad frames are listed and the rest carries on (exit 1 at the end).
// `urbanlabel info --model M`: what a model file holds (classes, priors, exemplars, vocabulary,
// quantiser, kernel, front-end settings, the MRF weights label will use).
// `urbanlabel info --pred OUT`: where an OUT of `label` stands (engine/eval/output_status.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "engine/eval/labelling_record.h"
#include "engine/eval/output_status.h"
#include "engine/io/atomic_file.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/io/dataset_summary.h"
#include "engine/label/pairwise_tuning.h"
#include "engine/learn/exemplars.h"
#include "engine/learn/model_file.h"

namespace ul::app {
namespace {

using nlohmann::json;

struct InfoArgs {
  std::string root;
  std::string model;
  std::string pred;  // an OUT of `label`
  std::string data;  // with --pred: the dataset, for the frames to do
  std::vector<std::string> sequences;
  std::string classmap = "semantickitti";
  std::string json_path;
  int threads = 0;
  size_t max_frames = 0;
};

// 1234567 -> "1,234,567": point counts run to hundreds of millions.
std::string Grouped(uint64_t v) {
  std::string digits = std::to_string(v);
  std::string out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string Percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f%%", 100.0 * fraction);
  return buf;
}

double Share(uint64_t part, uint64_t whole) {
  return whole == 0 ? 0.0 : static_cast<double>(part) / static_cast<double>(whole);
}

const char* Verdict(std::optional<bool> pass) {
  if (!pass) return "n/a";
  return *pass ? "ok" : "FAILED";
}

json OptionalJson(std::optional<double> v) { return v ? json(*v) : json(nullptr); }
json OptionalJson(std::optional<bool> v) { return v ? json(*v) : json(nullptr); }

void PrintSequence(const io::SequenceSummary& s, const io::ClassMap& map) {
  std::printf("\nsequence %s: %zu frames (%zu read, %zu bad)%s\n", s.name.c_str(), s.num_frames,
              s.frames_ok, s.bad_frames.size(), s.has_times ? "" : ", no times.txt");
  if (s.frames_ok > 0) {
    std::printf("  %-18s %d x %d%s\n", "image", s.image_width, s.image_height,
                s.image_size_varies ? " (varies between frames)" : "");
    std::printf("  %-18s min %s  median %s  max %s", "points per scan", Grouped(s.points_min).c_str(),
                Grouped(static_cast<uint64_t>(s.points_median)).c_str(),
                Grouped(s.points_max).c_str());
    if (s.nonfinite_dropped > 0) {
      std::printf("  (%s non-finite points dropped)", Grouped(s.nonfinite_dropped).c_str());
    }
    std::printf("\n  %-18s %s of %s points (per frame %s - %s); expected %s - %s: %s\n",
                "in camera view", Percent(s.in_view_fraction()).c_str(),
                Grouped(s.finite_points).c_str(), Percent(s.in_view_fraction_min).c_str(),
                Percent(s.in_view_fraction_max).c_str(), Percent(io::kInViewFractionMin).c_str(),
                Percent(io::kInViewFractionMax).c_str(), Verdict(s.in_view_check()));
  }
  if (s.labelled_frames > 0) {
    std::printf("  %-18s %zu frames, %s points (%s in view), class map '%s'\n", "labels",
                s.labelled_frames, Grouped(s.labelled_points).c_str(),
                Grouped(s.labelled_in_view).c_str(), map.name().c_str());
    std::printf("    %-20s %14s %8s %14s %8s\n", "class", "points", "share", "in view", "share");
    for (int k = 0; k < map.num_classes(); ++k) {
      std::printf("    %-20s %14s %8s %14s %8s\n", map.display_name(k).c_str(),
                  Grouped(s.class_points[k]).c_str(),
                  Percent(Share(s.class_points[k], s.labelled_points)).c_str(),
                  Grouped(s.class_points_in_view[k]).c_str(),
                  Percent(Share(s.class_points_in_view[k], s.labelled_in_view)).c_str());
    }
    std::printf("    %-20s %14s %8s %14s %8s\n", "(unmapped/ignore)", Grouped(s.ignore_points).c_str(),
                Percent(Share(s.ignore_points, s.labelled_points)).c_str(),
                Grouped(s.ignore_in_view).c_str(),
                Percent(Share(s.ignore_in_view, s.labelled_in_view)).c_str());
    if (s.road_class) {
      const auto f = s.road_lower_half_fraction();
      std::printf("  %-18s %s of %s in-view '%s' points in the lower image half; expected >= %s: %s\n",
                  "road check", f ? Percent(*f).c_str() : "n/a", Grouped(s.road_in_view).c_str(),
                  map.display_name(*s.road_class).c_str(), Percent(io::kRoadLowerHalfMin).c_str(),
                  Verdict(s.road_check()));
    } else {
      std::printf("  %-18s n/a (class map has no road class)\n", "road check");
    }
  } else if (s.frames_ok > 0) {
    std::printf("  %-18s none (no labels/*.label files)\n", "labels");
  }
  for (const io::FrameFault& f : s.bad_frames) {
    std::printf("  BAD FRAME %s/%s: %s\n", s.name.c_str(), f.frame.c_str(), f.message.c_str());
  }
}

json SequenceJson(const io::SequenceSummary& s, const io::ClassMap& map) {
  json j;
  j["name"] = s.name;
  j["frames"] = s.num_frames;
  j["frames_ok"] = s.frames_ok;
  j["has_times"] = s.has_times;
  j["image"] = {{"width", s.image_width}, {"height", s.image_height},
                {"size_varies", s.image_size_varies}};
  j["points_per_scan"] = {{"min", s.points_min}, {"median", s.points_median}, {"max", s.points_max}};
  j["file_points"] = s.file_points;
  j["nonfinite_dropped"] = s.nonfinite_dropped;
  j["finite_points"] = s.finite_points;
  j["in_view_points"] = s.in_view_points;
  j["in_view_fraction"] = s.in_view_fraction();
  j["in_view_fraction_per_frame"] = {{"min", s.in_view_fraction_min},
                                     {"max", s.in_view_fraction_max}};
  json classes = json::array();
  for (int k = 0; k < map.num_classes(); ++k) {
    classes.push_back({{"name", map.class_name(k)},
                       {"display", map.display_name(k)},
                       {"points", s.class_points[k]},
                       {"share", Share(s.class_points[k], s.labelled_points)},
                       {"in_view", s.class_points_in_view[k]},
                       {"in_view_share", Share(s.class_points_in_view[k], s.labelled_in_view)}});
  }
  j["labels"] = {{"frames", s.labelled_frames},
                 {"points", s.labelled_points},
                 {"in_view_points", s.labelled_in_view},
                 {"classes", classes},
                 {"ignore",
                  {{"points", s.ignore_points},
                   {"share", Share(s.ignore_points, s.labelled_points)},
                   {"in_view", s.ignore_in_view},
                   {"in_view_share", Share(s.ignore_in_view, s.labelled_in_view)}}}};
  j["checks"] = {
      {"in_view_fraction",
       {{"value", s.finite_points == 0 ? json(nullptr) : json(s.in_view_fraction())},
        {"min", io::kInViewFractionMin},
        {"max", io::kInViewFractionMax},
        {"pass", OptionalJson(s.in_view_check())}}},
      {"road_lower_half",
       {{"class", s.road_class ? json(map.class_name(*s.road_class)) : json(nullptr)},
        {"in_view_points", s.road_in_view},
        {"in_lower_half", s.road_in_lower_half},
        {"value", OptionalJson(s.road_lower_half_fraction())},
        {"min", io::kRoadLowerHalfMin},
        {"pass", OptionalJson(s.road_check())}}}};
  json bad = json::array();
  for (const io::FrameFault& f : s.bad_frames) bad.push_back({{"frame", f.frame}, {"error", f.message}});
  j["bad_frames"] = bad;
  return j;
}

int RunInfo(const InfoArgs& args) {
  auto class_map = io::ClassMap::Load(args.classmap);
  if (!class_map.ok()) throw CommandError{class_map.status().message()};
  std::optional<std::vector<std::string>> filter;
  if (!args.sequences.empty()) filter = args.sequences;
  auto names = io::ListSequenceNames(args.root, filter);
  if (!names.ok()) throw CommandError{names.status().message()};

  io::SummaryOptions options;
  options.max_threads = args.threads;
  options.max_frames = args.max_frames;

  std::printf("dataset '%s': %zu sequences, class map '%s' (%d classes, %s)\n", args.root.c_str(),
              names->size(), class_map->name().c_str(), class_map->num_classes(),
              class_map->source().c_str());
  json doc;
  doc["root"] = args.root;
  json cm_classes = json::array();
  for (int k = 0; k < class_map->num_classes(); ++k) cm_classes.push_back(class_map->class_name(k));
  doc["class_map"] = {{"name", class_map->name()}, {"source", class_map->source()},
                      {"classes", cm_classes}};
  doc["sequences"] = json::array();
  json bad_sequences = json::array();
  size_t bad_frames = 0, total_frames = 0;
  for (const std::string& name : *names) {
    auto seq = io::Sequence::Open(std::filesystem::path(args.root) / "sequences" / name);
    if (!seq.ok()) {
      std::printf("\nsequence %s: BAD SEQUENCE: %s\n", name.c_str(), seq.status().message().c_str());
      bad_sequences.push_back({{"name", name}, {"error", seq.status().message()}});
      continue;
    }
    const io::SequenceSummary summary = io::SummarizeSequence(*seq, *class_map, options);
    PrintSequence(summary, *class_map);
    json seq_json = SequenceJson(summary, *class_map);
    uint64_t claimed = 0;
    for (const uint64_t n : summary.class_points) claimed += n;
    if (summary.labelled_points > 0 && claimed == 0 && seq->size() > 0) {
      // The class map claims nothing of the sequence: most likely the wrong one (train refuses it).
      // Only then is the first frame's label file read again, for the ids and the map that fits.
      const std::filesystem::path first = seq->LabelPath(0);
      if (const auto mismatch = io::ClassMapMismatch(*class_map, std::span(&first, 1))) {
        std::printf("  %-18s %s\n", "class map check", mismatch->c_str());
        seq_json["class_map_check"] = *mismatch;
      }
    }
    std::fflush(stdout);
    doc["sequences"].push_back(std::move(seq_json));
    bad_frames += summary.bad_frames.size();
    total_frames += summary.num_frames;
  }
  doc["bad_sequences"] = bad_sequences;
  doc["bad_frames"] = bad_frames;
  doc["frames"] = total_frames;
  std::printf("\n%zu frames, %zu bad frames, %zu bad sequences\n", total_frames, bad_frames,
              bad_sequences.size());
  if (!args.json_path.empty()) {
    const Status written = io::WriteFileAtomic(args.json_path, doc.dump(2) + "\n");
    if (!written.ok()) throw CommandError{written.message()};
    std::printf("summary written to %s\n", args.json_path.c_str());
  }
  std::fflush(stdout);
  if (bad_frames > 0 || !bad_sequences.empty()) {
    const auto count = [](size_t n, const char* what) {
      return std::to_string(n) + " bad " + what + (n == 1 ? "" : "s");
    };
    std::string what;
    if (bad_frames > 0) what = count(bad_frames, "frame");
    if (!bad_sequences.empty()) {
      what += (what.empty() ? "" : " and ") + count(bad_sequences.size(), "sequence");
    }
    throw CommandError{what + " in '" + args.root + "' (listed above)"};
  }
  return 0;
}

// The model file's summary: printed, and as JSON with --json.
int RunModelInfo(const InfoArgs& args) {
  const auto file_bytes = io::ReadFile(args.model);
  if (!file_bytes.ok()) throw CommandError{file_bytes.status().message()};
  auto model = learn::ParseModel(*file_bytes, args.model);
  if (!model.ok()) throw CommandError{model.status().message()};
  char checksum[17];  // as labelling.json names the model
  std::snprintf(checksum, sizeof(checksum), "%016llx",
                static_cast<unsigned long long>(learn::ModelFileChecksum(*file_bytes)));
  const learn::TrainedModel& m = *model;
  const auto& e = m.exemplar_model.exemplars;
  const size_t K = m.class_names.size();
  const std::vector<size_t> exemplars = learn::ExemplarsPerClass(e, K);
  const bool counts = m.labelled_patches.size() == K;
  const uint64_t bytes = std::filesystem::file_size(args.model);
  std::printf("model %s: %.1f MB, %s, checksum %s\n", args.model.c_str(), static_cast<double>(bytes) / 1e6,
              counts ? "format 3" : "format 2 (no labelled-patch counts: `train --extend` needs a retrained model)",
              checksum);
  std::printf("classes (class map %s):\n  %-20s %8s %17s %10s\n", m.class_map_name.c_str(), "class", "prior",
              "labelled patches", "exemplars");
  json classes = json::array();
  for (size_t k = 0; k < K; ++k) {
    const std::string labelled = counts ? Grouped(m.labelled_patches[k]) : "-";
    std::printf("  %-20s %8.4f %17s %10s\n", m.class_names[k].c_str(), m.class_priors[k], labelled.c_str(),
                Grouped(exemplars[k]).c_str());
    classes.push_back({{"name", m.class_names[k]}, {"prior", m.class_priors[k]}, {"exemplars", exemplars[k]},
                       {"labelled_patches", counts ? json(m.labelled_patches[k]) : json(nullptr)}});
  }
  const char* kernel = kernels::LikelihoodKernelName(m.config.classifier.kernel);
  const uint64_t bound = m.config.max_exemplars_per_class;
  std::printf("exemplars: %s (%s), %u levels; kernel %s; sensor TP %g FP %g\n", Grouped(e.num_exemplars()).c_str(),
              bound == 0 ? "every candidate patch" : ("at most " + Grouped(bound) + " a class").c_str(), e.num_levels,
              kernel, m.exemplar_model.sensor.true_positive, m.exemplar_model.sensor.false_positive);
  std::printf("vocabulary: %s words, %u-d features; quantiser %s; Chow-Liu tree from %s observations\n",
              Grouped(m.vocabulary.size()).c_str(), m.vocabulary.dim,
              learn::QuantiserKindName(m.config.quantiser.kind), Grouped(m.training_observations).c_str());
  const auto& fe = m.config.frontend;
  std::printf("front end: superpixels sigma %g k %g min_size %d; plane cells %g m; patches of >= %d points\n",
              fe.superpixels.sigma, fe.superpixels.k, fe.superpixels.min_size, fe.planes.cell_size_m,
              fe.patches.min_points);
  std::printf("spatial co-occurrence: %s labelled edges\n", Grouped(m.spatial.edges).c_str());
  // What `label` will use for the MRF's pairwise terms, as it decides it.
  const std::filesystem::path weights_path = label::PairwiseWeightsPath(args.model);
  auto weights = label::LoadPairwiseWeights(weights_path);
  json weights_json = nullptr;
  if (!weights.ok()) {
    std::printf("MRF weights: %s is unreadable (%s)\n", weights_path.c_str(), weights.status().message().c_str());
  } else if (!weights->has_value()) {
    std::printf("MRF weights: no %s; label uses its defaults\n", weights_path.c_str());
  } else {
    const label::PairwiseWeights& w = **weights;
    std::printf("MRF weights (%s): lambda_s %g, lambda_t %g, temporal term %s, patch weight %s\n",
                weights_path.c_str(), w.lambda_s, w.lambda_t, mrf::TemporalTermName(w.temporal_term),
                mrf::PatchWeightName(w.patch_weight));
    weights_json = {{"file", weights_path.string()}, {"lambda_s", w.lambda_s}, {"lambda_t", w.lambda_t},
                    {"temporal_term", mrf::TemporalTermName(w.temporal_term)},
                    {"patch_weight", mrf::PatchWeightName(w.patch_weight)}};
  }
  if (!args.json_path.empty()) {
    json doc = {{"model", args.model},
                {"bytes", bytes},
                {"checksum", checksum},
                {"extendable", counts},
                {"class_map", m.class_map_name},
                {"classes", classes},
                {"exemplars", e.num_exemplars()},
                {"max_exemplars_per_class", bound},  // 0: no bound
                {"levels", e.num_levels},
                {"vocabulary_size", m.vocabulary.size()},
                {"feature_dim", m.vocabulary.dim},
                {"training_observations", m.training_observations},
                {"spatial_edges", m.spatial.edges},
                {"mrf_weights", weights_json},
                {"config", json::parse(learn::LearnConfigToJson(m.config))}};
    const Status written = io::WriteFileAtomic(args.json_path, doc.dump(2) + "\n");
    if (!written.ok()) throw CommandError{written.message()};
    std::printf("summary written to %s\n", args.json_path.c_str());
  }
  return 0;
}

// Where an OUT of `label` stands: per sequence the labelling that made it, frames done, frames
// holding something else, the last run's failures; and whether a run writes it now.
int RunPredInfo(const InfoArgs& args) {
  const eval::OutputStatus status = ValueOrThrow(eval::ReadOutputStatus(args.pred, args.data, args.sequences));
  std::printf("output '%s': %s\n", args.pred.c_str(),
              status.writer ? ("being written now by a run (pid " + *status.writer + ")").c_str()
                            : "no run is writing it");
  json doc = {{"out", args.pred}, {"writer_pid", status.writer ? json(*status.writer) : json(nullptr)}};
  doc["sequences"] = json::array();
  for (const auto& s : status.sequences) {
    std::string of = s.dataset_frames ? " of " + Grouped(*s.dataset_frames) : "";
    std::printf("\nsequence %s: %s%s frames done, %s failed in the last run\n", s.sequence.c_str(),
                Grouped(s.done).c_str(), of.c_str(), Grouped(s.failed).c_str());
    json j = {{"sequence", s.sequence}, {"done", s.done}, {"other", s.other}, {"failed", s.failed},
              {"dataset_frames", s.dataset_frames ? json(*s.dataset_frames) : json(nullptr)}};
    if (s.record) {
      std::printf("  made by %s\n", s.record->Summary().c_str());
      j["labelling"] = json::parse(eval::LabellingRecordJson(*s.record));
    } else {
      std::printf("  no labelling.json (outputs of an urbanlabel before it): what made them is not recorded\n");
    }
    if (s.other > 0) {
      std::printf("  %s frame(s) hold another labelling's outputs or miss a file: `label --resume` with this "
                  "labelling's model and settings makes them again\n",
                  Grouped(s.other).c_str());
    }
    doc["sequences"].push_back(std::move(j));
  }
  if (!args.json_path.empty()) {
    ThrowIfError(io::WriteFileAtomic(args.json_path, doc.dump(2) + "\n"));
    std::printf("summary written to %s\n", args.json_path.c_str());
  }
  return 0;
}

const CommandRegistrar kInfo(
    "info",
    "Summarise a KITTI-layout dataset (frames, points, camera view, labels, calibration checks) or, with --model, a "
    "model file",
    [](CLI::App* sub) -> std::function<int()> {
      auto args = std::make_shared<InfoArgs>();
      auto* root = sub->add_option("root", args->root, "Dataset root (holds sequences/<seq>/)");
      auto* model = sub->add_option("--model", args->model,
                                    "Summarise this model file instead (classes, priors, exemplars, vocabulary, "
                                    "kernel, front end, MRF weights)");
      auto* pred = sub->add_option("--pred", args->pred,
                                   "Summarise this OUT folder of `label` instead: per sequence the labelling that "
                                   "made it, frames done, the last run's failures, a run writing it now");
      sub->add_option("--data", args->data, "With --pred: the dataset labelled, to count the frames to do")
          ->needs(pred);
      root->excludes(model);
      root->excludes(pred);
      model->excludes(pred);
      sub->callback([root, model, pred] {
        if (root->count() == 0 && model->count() == 0 && pred->count() == 0) {
          throw CLI::RequiredError("root, --model or --pred");
        }
      });
      sub->add_option("--sequences", args->sequences, "Only these sequences, e.g. 00,02")
          ->delimiter(',');
      sub->add_option("--classmap", args->classmap,
                      "Class map: a name in data/classmaps/ or a .json path")
          ->capture_default_str();
      sub->add_option("--json", args->json_path, "Also write the summary as JSON (atomically)");
      sub->add_option("--threads", args->threads, "Frames read in parallel; 0: all cores")
          ->check(CLI::NonNegativeNumber)
          ->capture_default_str();
      sub->add_option("--max-frames", args->max_frames,
                      "Summarise only the first N frames of each sequence; 0: all")
          ->capture_default_str();
      return [args] {
        if (!args->pred.empty()) return RunPredInfo(*args);
        return args->model.empty() ? RunInfo(*args) : RunModelInfo(*args);
      };
    });

}  // namespace
}  // namespace ul::app

// engine/eval/evaluate.cc
// Frame-parallel scoring of labeller outputs; counts merge in frame order (SPEC section 6).
#include "engine/eval/evaluate.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <set>
#include <unordered_map>

#include "engine/eval/output_layout.h"
#include "engine/eval/patch_records.h"
#include "engine/io/atomic_file.h"

namespace ul::eval {
namespace fs = std::filesystem;

const char* StageKey(Stage stage) {
  switch (stage) {
    case Stage::kPreMrf:
      return "pre_mrf";
    case Stage::kSpatial:
      return "spatial";
    case Stage::kSpatioTemporal:
      return "spatiotemporal";
  }
  return "?";
}

const char* StageTitle(Stage stage) {
  switch (stage) {
    case Stage::kPreMrf:
      return "Pre MRF";
    case Stage::kSpatial:
      return "Spatial Context";
    case Stage::kSpatioTemporal:
      return "Spatio-Temporal Context";
  }
  return "?";
}

Result<std::vector<uint32_t>> ReadLabelFile(const fs::path& path) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, io::ReadFile(path));
  if (bytes.size() % 4 != 0) {
    std::string message = "'";  // built stepwise: g++ 12 warns (-Wrestrict) on "'" + temporary
    message += path.string();
    message += "' has " + std::to_string(bytes.size()) +
               " bytes; expected a multiple of 4 (uint32 per point)";
    return Status(ErrorCode::kCorruptData, message);
  }
  std::vector<uint32_t> labels(bytes.size() / 4);
  if (!labels.empty()) std::memcpy(labels.data(), bytes.data(), bytes.size());
  return labels;
}

namespace {

// Predicted .label value (low 16 bits) -> class index; -1 for 0 (unlabelled), -2 for an id that
// is no class's output id.
class OutputIds {
 public:
  explicit OutputIds(const io::ClassMap& classes) {
    for (int k = 0; k < classes.num_classes(); ++k) index_[classes.output_id(k) & 0xFFFFu] = k;
  }
  int ClassOf(uint32_t predicted) const {
    const uint32_t id = predicted & 0xFFFFu;
    if (id == 0) return -1;
    const auto it = index_.find(id);
    return it == index_.end() ? -2 : it->second;
  }

 private:
  std::unordered_map<uint32_t, int> index_;
};

struct FrameRef {
  std::string sequence;
  std::string frame;
  bool has_labels = false;
  bool has_patches = false;
};

Evaluation EmptyEvaluation(int k) {
  Evaluation e;
  for (auto& m : e.per_patch) m = ConfusionMatrix(k);
  for (auto& m : e.per_point) m = ConfusionMatrix(k);
  e.label_files = ConfusionMatrix(k);
  return e;
}

int StageLabel(const PatchRecord& p, int stage) {
  switch (stage) {
    case 0:
      return p.pre_mrf_label;
    case 1:
      return p.spatial_label;
    default:
      return p.spatiotemporal_label;
  }
}

Result<Evaluation> EvaluateFrame(const FrameRef& ref, const EvaluateOptions& options,
                                 const io::ClassMap& classes, const OutputIds& output_ids) {
  const int k = classes.num_classes();
  Evaluation e = EmptyEvaluation(k);
  e.frames = 1;
  const fs::path gt_path = GroundTruthLabelPath(options.data_root, ref.sequence, ref.frame);
  auto gt_raw = ReadLabelFile(gt_path);
  if (!gt_raw.ok()) {
    return Status(gt_raw.status().code(), "ground truth of sequence " + ref.sequence + " frame " +
                                              ref.frame + ": " + gt_raw.status().message());
  }
  std::vector<int> truth(gt_raw->size());
  for (size_t i = 0; i < truth.size(); ++i) truth[i] = classes.ClassOf((*gt_raw)[i]);

  if (ref.has_labels) {
    const fs::path path = PredictedLabelPath(options.pred_dir, ref.sequence, ref.frame);
    UL_ASSIGN_OR_RETURN(const auto predicted, ReadLabelFile(path));
    if (predicted.size() != truth.size()) {
      return Status(ErrorCode::kCorruptData,
                    "'" + path.string() + "' has " + std::to_string(predicted.size()) +
                        " points but its ground truth '" + gt_path.string() + "' has " +
                        std::to_string(truth.size()));
    }
    for (size_t i = 0; i < predicted.size(); ++i) {
      const int p = output_ids.ClassOf(predicted[i]);
      if (p == -2) {
        return Status(ErrorCode::kCorruptData, "'" + path.string() + "' point " +
                                                   std::to_string(i) + " has label " +
                                                   std::to_string(predicted[i] & 0xFFFFu) +
                                                   ", not an output id of class map '" +
                                                   classes.name() + "' (nor 0 = unlabelled)");
      }
      if (p >= 0 && truth[i] >= 0) e.label_files.Add(p, truth[i]);
    }
  }

  if (ref.has_patches) {
    e.frames_with_patches = 1;
    const fs::path path = PatchRecordPath(options.pred_dir, ref.sequence, ref.frame);
    UL_ASSIGN_OR_RETURN(const PatchRecordTable table, ReadPatchRecords(path));
    if (table.num_classes != k) {
      return Status(ErrorCode::kInvalidArgument,
                    "'" + path.string() + "' has " + std::to_string(table.num_classes) +
                        " classes but class map '" + classes.name() + "' has " + std::to_string(k));
    }
    const auto offsets = table.MemberOffsets();
    std::vector<uint64_t> histogram(static_cast<size_t>(k));
    for (size_t r = 0; r < table.rows.size(); ++r) {
      const PatchRecord& row = table.rows[r];
      ++e.patches;
      std::fill(histogram.begin(), histogram.end(), 0);
      for (size_t m = offsets[r]; m < offsets[r + 1]; ++m) {
        const uint32_t point = table.point_indices[m];
        if (point >= truth.size()) {
          return Status(ErrorCode::kCorruptData, "'" + path.string() + "' row " +
                                                     std::to_string(r) + " names point " +
                                                     std::to_string(point) + " but the scan has " +
                                                     std::to_string(truth.size()) + " points");
        }
        if (truth[point] >= 0) ++histogram[static_cast<size_t>(truth[point])];
      }
      // Majority class; ties go to the lower class index so the result is deterministic.
      const auto best = std::max_element(histogram.begin(), histogram.end());
      if (*best == 0) {
        ++e.patches_no_truth;
        continue;
      }
      const int majority = static_cast<int>(best - histogram.begin());
      const double purity = static_cast<double>(*best) / std::max<uint32_t>(row.point_count, 1);
      const bool pure = purity >= options.min_purity;
      if (!pure) ++e.patches_low_purity;
      for (int s = 0; s < kNumStages; ++s) {
        const int label = StageLabel(row, s);
        if (label < 0) {
          ++e.patches_unlabelled[static_cast<size_t>(s)];
          continue;
        }
        if (pure) e.per_patch[static_cast<size_t>(s)].Add(label, majority);
        for (int t = 0; t < k; ++t) {
          if (histogram[static_cast<size_t>(t)] > 0) {
            e.per_point[static_cast<size_t>(s)].Add(label, t, histogram[static_cast<size_t>(t)]);
          }
        }
      }
    }
  }
  return e;
}

void MergeInto(Evaluation* total, const Evaluation& e) {
  for (int s = 0; s < kNumStages; ++s) {
    total->per_patch[static_cast<size_t>(s)].Merge(e.per_patch[static_cast<size_t>(s)]);
    total->per_point[static_cast<size_t>(s)].Merge(e.per_point[static_cast<size_t>(s)]);
    total->patches_unlabelled[static_cast<size_t>(s)] +=
        e.patches_unlabelled[static_cast<size_t>(s)];
  }
  total->label_files.Merge(e.label_files);
  total->frames += e.frames;
  total->frames_with_patches += e.frames_with_patches;
  total->patches += e.patches;
  total->patches_low_purity += e.patches_low_purity;
  total->patches_no_truth += e.patches_no_truth;
}

Result<std::vector<FrameRef>> ListFrames(const EvaluateOptions& options) {
  const fs::path seq_root = options.pred_dir / "sequences";
  std::error_code ec;
  if (!fs::is_directory(seq_root, ec)) {
    return Status(ErrorCode::kNotFound,
                  "eval: '" + seq_root.string() + "' is not a folder (is --pred an OUT of label?)");
  }
  const std::vector<std::string> sequences = OutputSequences(options.pred_dir, options.sequences);
  std::vector<FrameRef> frames;
  for (const auto& seq : sequences) {
    const fs::path dir = seq_root / seq;
    if (!fs::is_directory(dir, ec)) {
      return Status(ErrorCode::kNotFound,
                    "eval: sequence " + seq + ": '" + dir.string() + "' does not exist");
    }
    std::set<std::string> label_stems, patch_stems;
    auto collect = [&](const fs::path& sub, const char* ext, std::set<std::string>* stems) {
      if (!fs::is_directory(sub, ec)) return;
      for (const auto& entry : fs::directory_iterator(sub, ec)) {
        if (entry.is_regular_file() && entry.path().extension() == ext) {
          stems->insert(entry.path().stem().string());
        }
      }
    };
    collect(dir / "labels", ".label", &label_stems);
    collect(dir / "patches", ".patches", &patch_stems);
    std::set<std::string> all = label_stems;
    all.insert(patch_stems.begin(), patch_stems.end());
    for (const auto& stem : all) {
      frames.push_back({seq, stem, label_stems.count(stem) > 0, patch_stems.count(stem) > 0});
    }
  }
  if (frames.empty()) {
    return Status(ErrorCode::kNotFound,
                  "eval: no .label or .patches files under '" + seq_root.string() + "'");
  }
  return frames;
}

}  // namespace

Status CheckMinPurity(double min_purity, std::string_view who) {
  if (min_purity >= 0.0 && min_purity <= 1.0) return Status::Ok();
  return Status(ErrorCode::kInvalidArgument,
                std::string(who) + ": min purity " + std::to_string(min_purity) + " is outside [0, 1]");
}

Result<Evaluation> Evaluate(const EvaluateOptions& options, const io::ClassMap& classes) {
  UL_RETURN_IF_ERROR(CheckMinPurity(options.min_purity, "eval"));
  UL_ASSIGN_OR_RETURN(const auto frames, ListFrames(options));
  const OutputIds output_ids(classes);
  std::vector<std::optional<Result<Evaluation>>> results(frames.size());
  tbb::task_arena arena(options.max_threads > 0 ? options.max_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, frames.size(), [&](size_t i) {
      results[i].emplace(EvaluateFrame(frames[i], options, classes, output_ids));
    });
  });
  Evaluation total = EmptyEvaluation(classes.num_classes());
  for (auto& r : results) {
    if (!r->ok()) return r->status();  // the first failing frame in frame order
    MergeInto(&total, r->value());
  }
  return total;
}

}  // namespace ul::eval

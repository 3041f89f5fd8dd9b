// engine/eval/evaluate.h
// Scores a labeller's outputs against ground truth (SPEC section 6; paper Sect. 7): per patch
// and per point, for the pre-MRF, spatial-only and spatio-temporal stages, plus the per-point
// .label files exactly as written.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "engine/eval/metrics.h"
#include "engine/io/classmap.h"
#include "engine/status.h"

namespace ul::eval {

/// The three stages of the paper's Table 3, in its column order.
enum class Stage { kPreMrf = 0, kSpatial = 1, kSpatioTemporal = 2 };
inline constexpr int kNumStages = 3;
/// JSON keys: "pre_mrf", "spatial", "spatiotemporal".
const char* StageKey(Stage stage);
/// Table headings: "Pre MRF", "Spatial Context", "Spatio-Temporal Context".
const char* StageTitle(Stage stage);

struct EvaluateOptions {
  std::filesystem::path pred_dir;      ///< OUT of `urbanlabel label`
  std::filesystem::path data_root;     ///< ROOT with sequences/<seq>/labels/<frame>.label
  std::vector<std::string> sequences;  ///< empty: every folder under OUT/sequences
  /// A patch is scored per patch when the majority ground-truth class holds at least this share
  /// of its points (ignored points count against it); 0..1.
  double min_purity = 0.5;
  int max_threads = 0;  ///< 0: all cores
};

/// Confusions are integer counts merged in frame order, so they do not depend on threads.
struct Evaluation {
  std::array<ConfusionMatrix, kNumStages> per_patch;  ///< patch = majority class of its points
  std::array<ConfusionMatrix, kNumStages> per_point;  ///< each member point gets its patch label
  ConfusionMatrix label_files;  ///< per point, from OUT/.../labels/*.label (0 = not scored)
  size_t frames = 0;            ///< frames with a label file or a patch record file
  size_t frames_with_patches = 0;
  size_t patches = 0;             ///< rows read
  size_t patches_low_purity = 0;  ///< not scored per patch: purity < min_purity
  size_t patches_no_truth = 0;    ///< not scored: no member point with a non-ignored class
  std::array<size_t, kNumStages> patches_unlabelled{};  ///< stage label -1: not scored
};

/// Walks OUT/sequences/<seq>/{labels,patches}, reads the matching ground truth under ROOT and
/// counts. Fails (naming the file and the fault) on a missing ground-truth file, a size mismatch
/// between prediction and truth, a predicted id that the class map does not define, a member
/// point index beyond the scan, a patch file whose class count differs from the map, or no
/// frames at all.
Result<Evaluation> Evaluate(const EvaluateOptions& options, const io::ClassMap& classes);

/// OK when `min_purity` (the share of a patch's points in its majority class needed to score it
/// per patch) is in [0, 1]; else an error "<who>: min purity <value> is outside [0, 1]" (NaN too,
/// which would score no patch at all). Evaluate and label::TunePairwiseWeights check with it.
Status CheckMinPurity(double min_purity, std::string_view who);

/// Reads a .label file (uint32 per point); kCorruptData when its size is not a multiple of 4.
Result<std::vector<uint32_t>> ReadLabelFile(const std::filesystem::path& path);

}  // namespace ul::eval

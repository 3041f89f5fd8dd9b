// engine/eval/report.h
// Presents an Evaluation: the paper's Table 3 layout (per class precision, recall, F0.5 for the
// three stages side by side, with the class-prior F0.5 of Fig. 9), the JSON report, and
// confusion matrices normalised both ways as PNG heat maps (Fig. 8).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "engine/eval/evaluate.h"
#include "engine/eval/metrics.h"
#include "engine/eval/timings.h"
#include "engine/io/classmap.h"
#include "engine/status.h"

namespace ul::eval {

/// One column group of a Table 3 style table.
struct TableColumn {
  std::string title;  ///< "Pre MRF"
  const ConfusionMatrix* counts;
};

/// Table 3 layout: Name | # <unit> | per column P[%] R[%] F0.5 | Prior F0.5; then a row with the
/// mean F0.5 over the classes present in the ground truth. F0.5 is printed x100 as in the paper.
/// The support and prior columns use the ground truth of the first column that scored anything.
std::string FormatClassTable(const io::ClassMap& classes, const std::vector<TableColumn>& columns,
                             const std::string& unit);

/// The printed report: per-patch table, per-point table (with the .label files as a fourth
/// column), counts of unscored patches, and the timing table when `timings` is non-empty.
std::string FormatReport(const Evaluation& eval, const io::ClassMap& classes, double min_purity,
                         const std::vector<StageTimingRow>& timings);

/// The JSON report (pretty, 2-space indent). Top level: `pre_mrf`, `spatial`, `spatiotemporal`
/// (per patch), `class_prior` (per patch), `per_patch` and `per_point` (each with the three
/// stages and `class_prior`; per_point also `label_files`), `classes`, counts, `timings`.
/// A stage object: `classes` {name: {precision, recall, f05, support, predicted}}, `mean_f05`
/// (null when no class is present), `classes_present`, `confusion` {`counts`,
/// `by_row_precision`, `by_column_recall`} (rows = predicted, columns = ground truth).
std::string ReportJson(const Evaluation& eval, const io::ClassMap& classes, double min_purity,
                       const std::vector<StageTimingRow>& timings);

/// Heat map of a K x K row-major matrix of values in [0, 1]: rows = predicted, columns = ground
/// truth, each cell shaded and labelled with its value, class names on both axes, a title.
/// kIoError / kInternal naming the path when OpenCV cannot encode or the write fails.
Status WriteConfusionPng(const std::filesystem::path& path, const std::vector<double>& matrix,
                         const io::ClassMap& classes, const std::string& title);

/// Fig. 9: per class, one bar per column (F0.5 of each stage), with the class-prior F0.5 as a
/// black tick across the group; classes absent from the ground truth are left out.
Status WriteF05Chart(const std::filesystem::path& path, const std::vector<TableColumn>& columns,
                     const io::ClassMap& classes, const std::string& title);

/// Writes f05_per_patch.png and f05_per_point.png (Fig. 9) and
/// confusion_<per_patch|per_point>_<stage>_<precision|recall>.png for the three stages
/// (per_point also label_files) into `dir`; returns the paths written.
Result<std::vector<std::filesystem::path>> WriteEvalPlots(const std::filesystem::path& dir,
                                                          const Evaluation& eval,
                                                          const io::ClassMap& classes);

}  // namespace ul::eval

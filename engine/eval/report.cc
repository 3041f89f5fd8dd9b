// engine/eval/report.cc
// Table 3 / Table 4 text, JSON report and Fig. 8 style heat maps of an Evaluation.
#include "engine/eval/report.h"

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "engine/io/atomic_file.h"

namespace ul::eval {
namespace fs = std::filesystem;

namespace {

std::string Fixed(double v, int width, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%*.*f", width, decimals, v);
  return buf;
}

std::string Dash(int width) { return std::string(static_cast<size_t>(width - 1), ' ') + "-"; }

std::string Pad(const std::string& s, size_t width) {
  return s.size() >= width ? s : s + std::string(width - s.size(), ' ');
}

std::string Center(const std::string& s, size_t width) {
  if (s.size() >= width) return s.substr(0, width);
  const size_t left = (width - s.size()) / 2;
  return std::string(left, ' ') + s + std::string(width - s.size() - left, ' ');
}

nlohmann::json MatrixJson(const std::vector<double>& m, int k) {
  nlohmann::json rows = nlohmann::json::array();
  for (int p = 0; p < k; ++p) {
    rows.push_back(std::vector<double>(m.begin() + p * k, m.begin() + (p + 1) * k));
  }
  return rows;
}

nlohmann::json ScoresJson(const StageScores& scores, const io::ClassMap& classes) {
  nlohmann::json j;
  nlohmann::json per_class = nlohmann::json::object();
  for (int c = 0; c < classes.num_classes(); ++c) {
    const ClassScores& s = scores.classes[static_cast<size_t>(c)];
    per_class[classes.class_name(c)] = {{"precision", s.precision},
                                        {"recall", s.recall},
                                        {"f05", s.f05},
                                        {"support", s.support},
                                        {"predicted", s.predicted}};
  }
  j["classes"] = std::move(per_class);
  j["mean_f05"] = scores.mean_f05 ? nlohmann::json(*scores.mean_f05) : nlohmann::json(nullptr);
  j["classes_present"] = scores.classes_present;
  return j;
}

nlohmann::json StageJson(const ConfusionMatrix& m, const io::ClassMap& classes) {
  nlohmann::json j = ScoresJson(ScoreConfusion(m), classes);
  const int k = m.num_classes();
  nlohmann::json counts = nlohmann::json::array();
  for (int p = 0; p < k; ++p) {
    std::vector<uint64_t> row;
    for (int t = 0; t < k; ++t) row.push_back(m.at(p, t));
    counts.push_back(row);
  }
  j["confusion"] = {{"layout", "rows = predicted class, columns = ground-truth class"},
                    {"counts", std::move(counts)},
                    {"by_row_precision", MatrixJson(m.RowNormalised(), k)},
                    {"by_column_recall", MatrixJson(m.ColumnNormalised(), k)}};
  return j;
}

nlohmann::json LevelJson(const std::array<ConfusionMatrix, kNumStages>& stages,
                         const io::ClassMap& classes) {
  nlohmann::json j;
  for (int s = 0; s < kNumStages; ++s) {
    j[StageKey(static_cast<Stage>(s))] = StageJson(stages[static_cast<size_t>(s)], classes);
  }
  j["class_prior"] = ScoresJson(ClassPriorScores(stages[0]), classes);
  return j;
}

// The three stages side by side; per point also the .label files as written.
std::vector<TableColumn> StageColumns(const Evaluation& eval, bool per_point) {
  std::vector<TableColumn> cols;
  for (int s = 0; s < kNumStages; ++s) {
    const auto& m =
        per_point ? eval.per_point[static_cast<size_t>(s)] : eval.per_patch[static_cast<size_t>(s)];
    cols.push_back({StageTitle(static_cast<Stage>(s)), &m});
  }
  if (per_point) cols.push_back({"Label files", &eval.label_files});
  return cols;
}

std::string FileName(const std::string& level, const std::string& stage, const char* view) {
  return "confusion_" + level + "_" + stage + "_" + view + ".png";
}

}  // namespace

std::string FormatClassTable(const io::ClassMap& classes, const std::vector<TableColumn>& columns,
                             const std::string& unit) {
  constexpr size_t kGroup = 27;  // "| P[%]   R[%]   F0.5   " per stage, padded for the title
  std::ostringstream out;
  const size_t name_width = 18;
  std::string head1 = Pad("Class", name_width) + Pad("", 11);
  std::string head2 = Pad("Name", name_width) + Pad("# " + unit, 11);
  for (const auto& col : columns) {
    head1 += "| " + Center(col.title, kGroup - 2);
    head2 += "|  P[%]    R[%]    F0.5   ";
  }
  head1 += "| Prior";
  head2 += "| F0.5";
  out << head1 << '\n' << head2 << '\n' << std::string(head2.size() + 2, '-') << '\n';

  std::vector<StageScores> scores;
  for (const auto& col : columns) scores.push_back(ScoreConfusion(*col.counts));
  // Support and priors come from the first column that scored anything (a run without patch
  // records has only its label files).
  size_t ref = 0;
  while (ref + 1 < columns.size() && columns[ref].counts->Total() == 0) ++ref;
  const StageScores prior = ClassPriorScores(*columns[ref].counts);
  for (int c = 0; c < classes.num_classes(); ++c) {
    const size_t ci = static_cast<size_t>(c);
    std::string line = Pad(classes.display_name(c), name_width) +
                       Pad(std::to_string(scores[ref].classes[ci].support), 11);
    for (const auto& s : scores) {
      const ClassScores& cs = s.classes[ci];
      // Undefined ratios print as "-": precision of a class never predicted, recall and F0.5
      // of a class absent from the ground truth.
      line += "| " + (cs.predicted > 0 ? Fixed(100 * cs.precision, 6, 1) : Dash(6)) + "  " +
              (cs.support > 0 ? Fixed(100 * cs.recall, 6, 1) : Dash(6)) + "  " +
              (cs.support > 0 ? Fixed(100 * cs.f05, 6, 1) : Dash(6)) + "   ";
    }
    line +=
        "| " + (prior.classes[ci].support > 0 ? Fixed(100 * prior.classes[ci].f05, 5, 1) : Dash(5));
    out << line << '\n';
  }
  std::string mean = Pad("Mean F0.5 (present)", name_width + 11);
  auto mean_text = [](const StageScores& s) {
    return s.mean_f05 ? Fixed(100 * *s.mean_f05, 6, 1) : Dash(6);
  };
  for (const auto& s : scores) mean += "|                 " + mean_text(s) + "   ";
  mean += "| " + mean_text(prior).substr(1);
  out << mean << '\n';
  return out.str();
}

std::string FormatReport(const Evaluation& eval, const io::ClassMap& classes, double min_purity,
                         const std::vector<StageTimingRow>& timings) {
  std::ostringstream out;
  const std::vector<TableColumn> patch_cols = StageColumns(eval, false);
  const std::vector<TableColumn> point_cols = StageColumns(eval, true);
  out << "Evaluation of " << eval.frames << " frames (" << eval.frames_with_patches
      << " with patch records), class map '" << classes.name() << "'\n\n";
  out << "Per patch (ground truth = majority class of the patch's points, purity >= "
      << Fixed(min_purity, 0, 2) << "; " << eval.per_patch[0].Total() << " of " << eval.patches
      << " patches scored; " << eval.patches_low_purity << " below purity, "
      << eval.patches_no_truth << " without ground truth)\n";
  out << FormatClassTable(classes, patch_cols, "Patches") << '\n';
  out << "Per point (points of scored stages and of the .label files; label 0 and ignored ground"
         " truth are not scored)\n";
  out << FormatClassTable(classes, point_cols, "Points") << '\n';
  out << "Prior F0.5: expected F0.5 of a classifier drawing label k with probability p_k, the\n"
         "share of class k in the scored ground truth: precision = recall = F0.5 = p_k (Fig. 9).\n";
  for (int s = 0; s < kNumStages; ++s) {
    if (eval.patches_unlabelled[static_cast<size_t>(s)] > 0) {
      out << StageTitle(static_cast<Stage>(s)) << ": "
          << eval.patches_unlabelled[static_cast<size_t>(s)] << " patches without a label\n";
    }
  }
  if (!timings.empty()) out << "\nTiming (ms per frame)\n" << FormatTimingTable(timings);
  return out.str();
}

std::string ReportJson(const Evaluation& eval, const io::ClassMap& classes, double min_purity,
                       const std::vector<StageTimingRow>& timings) {
  nlohmann::json j;
  j["classmap"] = classes.name();
  std::vector<std::string> names;
  for (int c = 0; c < classes.num_classes(); ++c) names.push_back(classes.class_name(c));
  j["classes"] = names;
  j["min_purity"] = min_purity;
  j["frames"] = eval.frames;
  j["frames_with_patches"] = eval.frames_with_patches;
  j["patches"] = eval.patches;
  j["patches_scored"] = eval.per_patch[0].Total();
  j["patches_low_purity"] = eval.patches_low_purity;
  j["patches_no_truth"] = eval.patches_no_truth;
  nlohmann::json unlabelled;
  for (int s = 0; s < kNumStages; ++s) {
    unlabelled[StageKey(static_cast<Stage>(s))] = eval.patches_unlabelled[static_cast<size_t>(s)];
  }
  j["patches_unlabelled"] = unlabelled;
  j["class_prior_definition"] =
      "label k drawn with probability p_k = share of class k in the scored ground truth; "
      "precision = recall = f05 = p_k";
  j["per_patch"] = LevelJson(eval.per_patch, classes);
  j["per_point"] = LevelJson(eval.per_point, classes);
  j["per_point"]["label_files"] = StageJson(eval.label_files, classes);
  // The per-patch results are also at top level, where the keys name them.
  for (const char* key : {"pre_mrf", "spatial", "spatiotemporal", "class_prior"}) {
    j[key] = j["per_patch"][key];
  }
  nlohmann::json t = nlohmann::json::array();
  for (const auto& row : timings) {
    t.push_back({{"stage", row.stage},
                 {"mean_ms", row.mean_ms},
                 {"max_ms", row.max_ms},
                 {"frames", row.frames}});
  }
  j["timings"] = std::move(t);
  return j.dump(2) + "\n";
}

namespace {
Status WritePng(const fs::path& path, const cv::Mat& img, const char* who);
}  // namespace

Status WriteConfusionPng(const fs::path& path, const std::vector<double>& matrix,
                         const io::ClassMap& classes, const std::string& title) {
  const int k = classes.num_classes();
  if (matrix.size() != static_cast<size_t>(k) * k) {
    return Status(ErrorCode::kInvalidArgument,
                  "WriteConfusionPng: " + std::to_string(matrix.size()) + " values for a " +
                      std::to_string(k) + "x" + std::to_string(k) + " matrix");
  }
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  constexpr int kCell = 84;
  int baseline = 0;
  int name_w = 0;
  for (int c = 0; c < k; ++c) {
    name_w =
        std::max(name_w, cv::getTextSize(classes.class_name(c), font, 0.5, 1, &baseline).width);
  }
  const int left = name_w + 44;  // names + the rotated "predicted" axis label
  const int top = 92;            // title, axis label, column names
  const int width = std::max(left + k * kCell + 16, 420);
  const int height = top + k * kCell + 16;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, title, {10, 24}, font, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, "ground truth ->", {left, 50}, font, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
  // Vertical axis label: draw horizontally on a strip, rotate it into place.
  {
    const std::string label = "predicted ->";
    const cv::Size sz = cv::getTextSize(label, font, 0.45, 1, &baseline);
    cv::Mat strip(sz.height + 8, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(strip, label, {2, sz.height + 2}, font, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(strip, rotated, cv::ROTATE_90_CLOCKWISE);
    const int h = std::min(rotated.rows, height - top);
    rotated(cv::Rect(0, 0, rotated.cols, h)).copyTo(img(cv::Rect(6, top, rotated.cols, h)));
  }
  for (int c = 0; c < k; ++c) {
    const std::string& name = classes.class_name(c);
    // Column names shrink to fit a cell.
    double scale = 0.45;
    cv::Size sz = cv::getTextSize(name, font, scale, 1, &baseline);
    if (sz.width > kCell - 6) {
      scale *= static_cast<double>(kCell - 6) / sz.width;
      sz = cv::getTextSize(name, font, scale, 1, &baseline);
    }
    cv::putText(img, name, {left + c * kCell + (kCell - sz.width) / 2, top - 10}, font, scale,
                {0, 0, 0}, 1, cv::LINE_AA);
    cv::putText(img, name, {left - name_w - 8, top + c * kCell + kCell / 2 + 5}, font, 0.5,
                {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (int p = 0; p < k; ++p) {
    for (int t = 0; t < k; ++t) {
      const double v = std::clamp(matrix[static_cast<size_t>(p) * k + t], 0.0, 1.0);
      // White (0) to dark blue (1), in BGR.
      const cv::Scalar shade(255 - v * (255 - 140), 255 - v * (255 - 50), 255 - v * (255 - 10));
      const cv::Rect cell(left + t * kCell, top + p * kCell, kCell, kCell);
      cv::rectangle(img, cell, shade, cv::FILLED);
      cv::rectangle(img, cell, {200, 200, 200}, 1);
      if (p == t) cv::rectangle(img, cell, {0, 0, 0}, 2);
      const std::string text = Fixed(v, 0, 2);
      const cv::Size sz = cv::getTextSize(text, font, 0.55, 1, &baseline);
      cv::putText(img, text, {cell.x + (kCell - sz.width) / 2, cell.y + (kCell + sz.height) / 2},
                  font, 0.55, v > 0.5 ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0), 1,
                  cv::LINE_AA);
    }
  }
  return WritePng(path, img, "WriteConfusionPng");
}

namespace {
Status WritePng(const fs::path& path, const cv::Mat& img, const char* who) {
  std::vector<uchar> png;
  try {
    if (!cv::imencode(".png", img, png)) {
      return Status(ErrorCode::kInternal,
                    std::string(who) + ": OpenCV cannot encode '" + path.string() + "'");
    }
  } catch (const cv::Exception& e) {
    return Status(ErrorCode::kInternal,
                  std::string(who) + ": '" + path.string() + "': " + e.what());
  }
  return io::WriteFileAtomic(
      path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}
}  // namespace

Status WriteF05Chart(const fs::path& path, const std::vector<TableColumn>& columns,
                     const io::ClassMap& classes, const std::string& title) {
  if (columns.empty()) return Status(ErrorCode::kInvalidArgument, "WriteF05Chart: no columns");
  std::vector<StageScores> scores;
  for (const auto& col : columns) scores.push_back(ScoreConfusion(*col.counts));
  size_t ref = 0;
  while (ref + 1 < columns.size() && columns[ref].counts->Total() == 0) ++ref;
  const StageScores prior = ClassPriorScores(*columns[ref].counts);
  std::vector<int> present;
  for (int c = 0; c < classes.num_classes(); ++c) {
    if (prior.classes[static_cast<size_t>(c)].support > 0) present.push_back(c);
  }
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  constexpr int kBar = 18, kGap = 26, kPlotH = 260, kLeft = 50, kTop = 40;
  const int group = static_cast<int>(columns.size()) * kBar;
  const int legend_h = 22 * static_cast<int>(columns.size() + 1) + 10;
  const int width = std::max(kLeft + static_cast<int>(present.size()) * (group + kGap) + 20, 460);
  const int height = kTop + kPlotH + 40 + legend_h;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, title, {10, 24}, font, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  // Axis with ticks at 0, 0.25, ..., 1.
  for (int i = 0; i <= 4; ++i) {
    const int y = kTop + kPlotH - i * kPlotH / 4;
    cv::line(img, {kLeft, y}, {width - 10, y}, {225, 225, 225}, 1);
    cv::putText(img, Fixed(i * 0.25, 0, 2), {8, y + 4}, font, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
  }
  const cv::Scalar palette[] = {{60, 140, 230}, {80, 180, 80}, {170, 80, 40}, {150, 150, 150}};
  for (size_t g = 0; g < present.size(); ++g) {
    const int c = present[g];
    const int x0 = kLeft + 10 + static_cast<int>(g) * (group + kGap);
    for (size_t s = 0; s < scores.size(); ++s) {
      const double f = scores[s].classes[static_cast<size_t>(c)].f05;
      const int h = static_cast<int>(f * kPlotH + 0.5);
      const int x = x0 + static_cast<int>(s) * kBar;
      cv::rectangle(img, cv::Rect(x, kTop + kPlotH - h, kBar - 3, std::max(h, 1)), palette[s % 4],
                    cv::FILLED);
    }
    const int yp =
        kTop + kPlotH - static_cast<int>(prior.classes[static_cast<size_t>(c)].f05 * kPlotH + 0.5);
    cv::line(img, {x0 - 3, yp}, {x0 + group, yp}, {0, 0, 0}, 2);
    double scale = 0.42;
    int baseline = 0;
    cv::Size sz = cv::getTextSize(classes.class_name(c), font, scale, 1, &baseline);
    if (sz.width > group + kGap - 4) {
      scale *= static_cast<double>(group + kGap - 4) / sz.width;
      sz = cv::getTextSize(classes.class_name(c), font, scale, 1, &baseline);
    }
    cv::putText(img, classes.class_name(c), {x0 + (group - sz.width) / 2, kTop + kPlotH + 18}, font,
                scale, {0, 0, 0}, 1, cv::LINE_AA);
  }
  int y = kTop + kPlotH + 44;
  for (size_t s = 0; s < columns.size(); ++s, y += 22) {
    cv::rectangle(img, cv::Rect(kLeft, y - 11, 14, 14), palette[s % 4], cv::FILLED);
    cv::putText(img, columns[s].title, {kLeft + 22, y}, font, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::line(img, {kLeft, y - 4}, {kLeft + 14, y - 4}, {0, 0, 0}, 2);
  cv::putText(img, "class prior (expected F0.5 = p_k)", {kLeft + 22, y}, font, 0.45, {0, 0, 0}, 1,
              cv::LINE_AA);
  return WritePng(path, img, "WriteF05Chart");
}

Result<std::vector<fs::path>> WriteEvalPlots(const fs::path& dir, const Evaluation& eval,
                                             const io::ClassMap& classes) {
  std::vector<fs::path> written;
  const std::vector<TableColumn> patch_cols = StageColumns(eval, false);
  const std::vector<TableColumn> point_cols = StageColumns(eval, true);
  UL_RETURN_IF_ERROR(WriteF05Chart(dir / "f05_per_patch.png", patch_cols, classes,
                                   "F0.5 per class, per patch (Fig. 9)"));
  UL_RETURN_IF_ERROR(WriteF05Chart(dir / "f05_per_point.png", point_cols, classes,
                                   "F0.5 per class, per point (Fig. 9)"));
  written.push_back(dir / "f05_per_patch.png");
  written.push_back(dir / "f05_per_point.png");
  auto write_pair = [&](const ConfusionMatrix& m, const std::string& level,
                        const std::string& stage, const std::string& title) -> Status {
    const fs::path precision = dir / FileName(level, stage, "precision");
    const fs::path recall = dir / FileName(level, stage, "recall");
    UL_RETURN_IF_ERROR(
        WriteConfusionPng(precision, m.RowNormalised(), classes, title + ", by row (precision)"));
    UL_RETURN_IF_ERROR(
        WriteConfusionPng(recall, m.ColumnNormalised(), classes, title + ", by column (recall)"));
    written.push_back(precision);
    written.push_back(recall);
    return Status::Ok();
  };
  for (int s = 0; s < kNumStages; ++s) {
    const auto stage = static_cast<Stage>(s);
    UL_RETURN_IF_ERROR(write_pair(eval.per_patch[static_cast<size_t>(s)], "per_patch",
                                  StageKey(stage), std::string(StageTitle(stage)) + ", per patch"));
    UL_RETURN_IF_ERROR(write_pair(eval.per_point[static_cast<size_t>(s)], "per_point",
                                  StageKey(stage), std::string(StageTitle(stage)) + ", per point"));
  }
  UL_RETURN_IF_ERROR(
      write_pair(eval.label_files, "per_point", "label_files", "Label files, per point"));
  return written;
}

}  // namespace ul::eval

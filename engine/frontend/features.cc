// engine/frontend/features.cc
// Table 2 features (front end step 4). The rows that the windows touch are swept top to bottom
// keeping per-column sums over the 15 window rows (one add and one remove per pixel per row
// step); along each row the window over those columns slides from point to point in ascending x.
#include "engine/frontend/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace ul::frontend {
namespace {

constexpr int kHalf = kWindow / 2;
// Per column: 15 hue bins, 15 saturation bins and 2 pad as uint16 (a column holds at most 15
// pixels, a window 225: no wrap), 64 bytes; then the moments as int32: sum cos, sum sin,
// sum s, sum s^2 (|window sum| <= 225 * 65025).
constexpr int kBinLanes = 32;
constexpr int kMoments = 4;
constexpr int kCos = 0, kSin = 1, kSum = 2, kSumSq = 3;

struct Tables {
  std::array<uint8_t, 256> hue_bin{}, sat_bin{};
  std::array<int32_t, 256> cos_q{}, sin_q{};
  Tables() {
    for (int h = 0; h < 256; ++h) {
      // Hue is 0..179 in OpenCV's 8-bit HSV; clamp defensively.
      const int hh = std::min(h, 179);
      hue_bin[h] = static_cast<uint8_t>(hh / 12);
      sat_bin[h] = static_cast<uint8_t>(kHueBins + h * kSatBins / 256);
      const double a = 2.0 * M_PI * hh / 180.0;
      cos_q[h] = static_cast<int32_t>(std::lround(std::cos(a) * kHueTrigScale));
      sin_q[h] = static_cast<int32_t>(std::lround(std::sin(a) * kHueTrigScale));
    }
  }
};
const Tables& GetTables() {
  static const Tables t;
  return t;
}

// The vertical running sums over the window rows, one entry per image column.
struct ColumnSums {
  std::vector<uint16_t> bins;    // width x kBinLanes
  std::vector<int32_t> moments;  // width x kMoments
};

// One pixel of an HSV row into (kSign +1) or out of (-1) its column's bin counts (uint16
// arithmetic wraps, and the true counts never leave 0..225), its moments into `delta`.
template <int kSign>
void CountPixel(const Tables& t, const uint8_t* hsv, uint16_t* bins, int32_t* delta) {
  const int h = hsv[0], s = hsv[1];
  bins[t.hue_bin[h]] = static_cast<uint16_t>(bins[t.hue_bin[h]] + kSign);
  bins[t.sat_bin[s]] = static_cast<uint16_t>(bins[t.sat_bin[s]] + kSign);
  delta[kCos] += kSign * t.cos_q[h];
  delta[kSin] += kSign * t.sin_q[h];
  delta[kSum] += kSign * s;
  delta[kSumSq] += kSign * s * s;
}

// Adds image row `add` and removes row `remove` (either may be null: the window is clipped at
// the image's top or bottom) in one pass over the columns. Cost per column: 2 bin increments and
// 2 decrements (scattered within its 64 bytes) and one 4-lane moment update per row step.
void SlideRows(const uint8_t* add, const uint8_t* remove, int width, ColumnSums* sums) {
  const Tables& t = GetTables();
  uint16_t* bins = sums->bins.data();
  int32_t* m = sums->moments.data();
  for (int x = 0; x < width; ++x, bins += kBinLanes, m += kMoments) {
    int32_t delta[kMoments] = {0, 0, 0, 0};
    if (add != nullptr) CountPixel<+1>(t, add + 3 * x, bins, delta);
    if (remove != nullptr) CountPixel<-1>(t, remove + 3 * x, bins, delta);
    for (int k = 0; k < kMoments; ++k) m[k] += delta[k];
  }
}

// The sums over the window's columns [x0, x1], kept while the points of one row are visited in
// ascending x: both ends only move right, so the window slides (a column added at the right, one
// removed at the left) or, past a gap wider than the window, is summed afresh, whichever touches
// fewer columns. Cost per row: about min(2 * gap, 15) column updates per point (36 lanes each),
// instead of a prefix sum over the whole row (width x 36 lanes) per row with points.
class WindowSums {
 public:
  explicit WindowSums(const ColumnSums& columns) : columns_(&columns) {}
  // Moves the window to columns [x0, x1] (x0 >= the previous x0, x1 >= the previous x1 since
  // Reset()).
  void MoveTo(int x0, int x1) {
    if (x0_ < 0 || (x0 - x0_) + (x1 - x1_) > x1 - x0 + 1) {
      std::fill(std::begin(bins_), std::end(bins_), uint16_t{0});
      std::fill(std::begin(moments_), std::end(moments_), 0);
      for (int x = x0; x <= x1; ++x) Column<+1>(x);
    } else {
      for (int x = x1_ + 1; x <= x1; ++x) Column<+1>(x);
      for (int x = x0_; x < x0; ++x) Column<-1>(x);
    }
    x0_ = x0;
    x1_ = x1;
  }
  void Reset() { x0_ = x1_ = -1; }
  uint16_t bin(int b) const { return bins_[b]; }
  int32_t moment(int k) const { return moments_[k]; }

 private:
  template <int kSign>  // +1: add column x, -1: remove it
  void Column(int x) {
    const uint16_t* b = columns_->bins.data() + static_cast<size_t>(x) * kBinLanes;
    const int32_t* m = columns_->moments.data() + static_cast<size_t>(x) * kMoments;
    for (int l = 0; l < kBinLanes; ++l) bins_[l] = static_cast<uint16_t>(kSign > 0 ? bins_[l] + b[l] : bins_[l] - b[l]);
    for (int k = 0; k < kMoments; ++k) moments_[k] += kSign > 0 ? m[k] : -m[k];
  }
  const ColumnSums* columns_;
  int x0_ = -1, x1_ = -1;
  alignas(64) uint16_t bins_[kBinLanes] = {};
  int32_t moments_[kMoments] = {};
};

}  // namespace

Result<std::vector<float>> ComputePointFeatures(const cv::Mat& bgr,
                                                std::span<const Eigen::Vector2f> pixels,
                                                std::span<const Eigen::Vector3f> normals,
                                                const Eigen::Vector3f& up) {
  const auto bad = [](const std::string& what) {
    return Status(ErrorCode::kInvalidArgument, "ComputePointFeatures: " + what);
  };
  if (bgr.empty() || bgr.type() != CV_8UC3) return bad("the image is empty or not CV_8UC3 (BGR)");
  if (bgr.cols < kWindow || bgr.rows < kWindow) {
    return bad("the image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
               "; expected at least the 15x15 feature window");
  }
  if (pixels.size() != normals.size()) {
    return bad(std::to_string(pixels.size()) + " pixels but " + std::to_string(normals.size()) +
               " normals");
  }
  if (!(std::abs(up.norm() - 1.0f) < 1e-3f)) return bad("the vertical axis is not a unit vector");
  const int width = bgr.cols, height = bgr.rows;
  const size_t n = pixels.size();
  for (size_t i = 0; i < n; ++i) {
    const float u = pixels[i].x(), v = pixels[i].y();
    if (!(u >= 0.0f && v >= 0.0f && u < static_cast<float>(width) && v < static_cast<float>(height))) {
      return bad("pixel " + std::to_string(i) + " (" + std::to_string(u) + ", " + std::to_string(v) +
                 ") is outside the " + std::to_string(width) + "x" + std::to_string(height) + " image");
    }
  }
  std::vector<float> out(n * kFeatureDim);
  if (n == 0) return out;

  // Points bucketed by row, ascending x inside each row (two stable counting sorts: by column,
  // then by row), so the sweep visits each row once and each row's windows move rightwards.
  std::vector<uint32_t> row_start(height + 1, 0), by_row(n);
  {
    std::vector<uint32_t> col_start(width + 1, 0), by_col(n);
    for (size_t i = 0; i < n; ++i) ++col_start[static_cast<int>(pixels[i].x()) + 1];
    for (int x = 0; x < width; ++x) col_start[x + 1] += col_start[x];
    for (size_t i = 0; i < n; ++i) by_col[col_start[static_cast<int>(pixels[i].x())]++] = static_cast<uint32_t>(i);
    for (size_t i = 0; i < n; ++i) ++row_start[static_cast<int>(pixels[i].y()) + 1];
    for (int y = 0; y < height; ++y) row_start[y + 1] += row_start[y];
    std::vector<uint32_t> cursor(row_start.begin(), row_start.end() - 1);
    for (const uint32_t i : by_col) by_row[cursor[static_cast<int>(pixels[i].y())]++] = i;
  }
  int first_row = 0, last_row = height - 1;
  while (row_start[first_row + 1] == 0) ++first_row;
  while (row_start[last_row] == n) --last_row;

  // HSV only of the rows the windows touch.
  const int r0 = std::max(0, first_row - kHalf), r1 = std::min(height - 1, last_row + kHalf);
  cv::Mat hsv;
  cv::cvtColor(bgr.rowRange(r0, r1 + 1), hsv, cv::COLOR_BGR2HSV);
  auto hsv_row = [&](int y) { return hsv.ptr<uint8_t>(y - r0); };

  ColumnSums columns;
  columns.bins.assign(static_cast<size_t>(width) * kBinLanes, 0);
  columns.moments.assign(static_cast<size_t>(width) * kMoments, 0);
  // Window rows of the current row y are [y - kHalf, y + kHalf] clipped; start at first_row.
  for (int y = std::max(0, first_row - kHalf); y <= std::min(height - 1, first_row + kHalf); ++y) {
    SlideRows(hsv_row(y), nullptr, width, &columns);
  }
  WindowSums window(columns);
  for (int y = first_row; y <= last_row; ++y) {
    if (y > first_row) {
      SlideRows(y + kHalf < height ? hsv_row(y + kHalf) : nullptr,
                y - kHalf - 1 >= 0 ? hsv_row(y - kHalf - 1) : nullptr, width, &columns);
    }
    const int rows_in = std::min(height - 1, y + kHalf) - std::max(0, y - kHalf) + 1;
    window.Reset();
    for (uint32_t k = row_start[y]; k < row_start[y + 1]; ++k) {
      const uint32_t i = by_row[k];
      const int x = static_cast<int>(pixels[i].x());
      const int x0 = std::max(0, x - kHalf), x1 = std::min(width - 1, x + kHalf);
      window.MoveTo(x0, x1);
      const int count = rows_in * (x1 - x0 + 1);
      const float inv = 1.0f / static_cast<float>(count);
      float* f = out.data() + static_cast<size_t>(i) * kFeatureDim;
      for (int b = 0; b < kHueBins + kSatBins; ++b) f[b] = static_cast<float>(window.bin(b)) * inv;
      const double cnt = count;
      const double mc = window.moment(kCos) / (cnt * kHueTrigScale);
      const double ms = window.moment(kSin) / (cnt * kHueTrigScale);
      f[feature_index::kHueVar] =
          static_cast<float>(std::clamp(1.0 - std::sqrt(mc * mc + ms * ms), 0.0, 1.0));
      const double mean = window.moment(kSum) / cnt, mean_sq = window.moment(kSumSq) / cnt;
      f[feature_index::kSatVar] =
          static_cast<float>(std::max(0.0, mean_sq - mean * mean) / (255.0 * 255.0));
      f[feature_index::kCosVertical] = std::abs(normals[i].dot(up));
      f[feature_index::kU] = pixels[i].x() / static_cast<float>(width);
      f[feature_index::kV] = pixels[i].y() / static_cast<float>(height);
    }
  }
  return out;
}

}  // namespace ul::frontend

// engine/frontend/features.cc
// Table 2 features (front end step 4). Window statistics are O(1) per point: the rows that the
// windows touch are swept top to bottom keeping per-column sums over the 15 window rows (two
// updates per pixel per row step), and a prefix sum of those columns along the row turns each
// window into one subtraction of two 36-lane integer vectors.
#include "engine/frontend/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace ul::frontend {
namespace {

// Integer lanes per column: 15 hue bins, 15 saturation bins, 2 pad, then sum cos, sum sin,
// sum s, sum s^2. 40 keeps the rows a multiple of 8 lanes for the vectoriser.
constexpr int kLanes = 40;
constexpr int kCos = 32, kSin = 33, kSum = 34, kSumSq = 35;
constexpr int kHalf = kWindow / 2;

struct Tables {
  std::array<uint8_t, 256> hue_bin{}, sat_bin{};
  std::array<int32_t, 256> cos_q{}, sin_q{};
  Tables() {
    for (int h = 0; h < 256; ++h) {
      // Hue is 0..179 in OpenCV's 8-bit HSV; clamp defensively.
      const int hh = std::min(h, 179);
      hue_bin[h] = static_cast<uint8_t>(hh / 12);
      sat_bin[h] = static_cast<uint8_t>(h * kSatBins / 256);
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

// Adds (sign = +1) or removes (-1) image row `hsv_row` to the column sums.
// Sums are uint32 and wrap: a window sum is a difference of prefix sums, exact modulo 2^32, and
// every true window sum fits (|sum| <= 225 * 65025).
void AccumulateRow(const uint8_t* hsv_row, int width, int32_t sign, uint32_t* col) {
  const Tables& t = GetTables();
  const auto u = [](int32_t v) { return static_cast<uint32_t>(v); };
  for (int x = 0; x < width; ++x, col += kLanes) {
    const int h = hsv_row[3 * x], s = hsv_row[3 * x + 1];
    col[t.hue_bin[h]] += u(sign);
    col[kHueBins + t.sat_bin[s]] += u(sign);
    col[kCos] += u(sign * t.cos_q[h]);
    col[kSin] += u(sign * t.sin_q[h]);
    col[kSum] += u(sign * s);
    col[kSumSq] += u(sign * s * s);
  }
}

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

  // Points bucketed by row (counting sort), so the sweep visits each row once.
  std::vector<uint32_t> row_start(height + 1, 0), by_row(n);
  for (size_t i = 0; i < n; ++i) ++row_start[static_cast<int>(pixels[i].y()) + 1];
  for (int y = 0; y < height; ++y) row_start[y + 1] += row_start[y];
  {
    std::vector<uint32_t> cursor(row_start.begin(), row_start.end() - 1);
    for (size_t i = 0; i < n; ++i) by_row[cursor[static_cast<int>(pixels[i].y())]++] = static_cast<uint32_t>(i);
  }
  int first_row = 0, last_row = height - 1;
  while (row_start[first_row + 1] == 0) ++first_row;
  while (row_start[last_row] == n) --last_row;

  // HSV only of the rows the windows touch.
  const int r0 = std::max(0, first_row - kHalf), r1 = std::min(height - 1, last_row + kHalf);
  cv::Mat hsv;
  cv::cvtColor(bgr.rowRange(r0, r1 + 1), hsv, cv::COLOR_BGR2HSV);
  auto hsv_row = [&](int y) { return hsv.ptr<uint8_t>(y - r0); };

  std::vector<uint32_t> col(static_cast<size_t>(width) * kLanes, 0);
  std::vector<uint32_t> prefix(static_cast<size_t>(width + 1) * kLanes, 0);
  // Window rows of the current row y are [y - kHalf, y + kHalf] clipped; start at first_row.
  for (int y = std::max(0, first_row - kHalf); y <= std::min(height - 1, first_row + kHalf); ++y) {
    AccumulateRow(hsv_row(y), width, 1, col.data());
  }
  for (int y = first_row; y <= last_row; ++y) {
    if (y > first_row) {
      if (y + kHalf < height) AccumulateRow(hsv_row(y + kHalf), width, 1, col.data());
      if (y - kHalf - 1 >= 0) AccumulateRow(hsv_row(y - kHalf - 1), width, -1, col.data());
    }
    if (row_start[y] == row_start[y + 1]) continue;
    for (int x = 0; x < width; ++x) {
      const uint32_t* c = col.data() + static_cast<size_t>(x) * kLanes;
      const uint32_t* p = prefix.data() + static_cast<size_t>(x) * kLanes;
      uint32_t* q = prefix.data() + static_cast<size_t>(x + 1) * kLanes;
      for (int l = 0; l < kLanes; ++l) q[l] = p[l] + c[l];
    }
    const int rows_in = std::min(height - 1, y + kHalf) - std::max(0, y - kHalf) + 1;
    for (uint32_t k = row_start[y]; k < row_start[y + 1]; ++k) {
      const uint32_t i = by_row[k];
      const int x = static_cast<int>(pixels[i].x());
      const int x0 = std::max(0, x - kHalf), x1 = std::min(width - 1, x + kHalf);
      const uint32_t* hi = prefix.data() + static_cast<size_t>(x1 + 1) * kLanes;
      const uint32_t* lo = prefix.data() + static_cast<size_t>(x0) * kLanes;
      uint32_t s[kLanes];
      for (int l = 0; l < kLanes; ++l) s[l] = hi[l] - lo[l];
      const int count = rows_in * (x1 - x0 + 1);
      const float inv = 1.0f / static_cast<float>(count);
      float* f = out.data() + static_cast<size_t>(i) * kFeatureDim;
      for (int b = 0; b < kHueBins + kSatBins; ++b) f[b] = static_cast<float>(s[b]) * inv;
      const double cnt = count;
      const double mc = static_cast<int32_t>(s[kCos]) / (cnt * kHueTrigScale);
      const double ms = static_cast<int32_t>(s[kSin]) / (cnt * kHueTrigScale);
      f[feature_index::kHueVar] =
          static_cast<float>(std::clamp(1.0 - std::sqrt(mc * mc + ms * ms), 0.0, 1.0));
      const double mean = s[kSum] / cnt, mean_sq = s[kSumSq] / cnt;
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

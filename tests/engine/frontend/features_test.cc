// Compares the O(1)-per-window features with a brute-force loop over each 15x15 window (clipped
// at the borders), on random images and points including corners, edges, rows far apart and rows
// crowded enough that the window slides along them column by column.
// Histograms and the integer moment sums are exact; the variances go through double arithmetic
// in both, so they agree to 1e-6.
#include "engine/frontend/features.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

namespace ul::frontend {
namespace {

std::vector<float> BruteForce(const cv::Mat& bgr, const Eigen::Vector2f& px, const Eigen::Vector3f& normal,
                              const Eigen::Vector3f& up) {
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  const int cx = static_cast<int>(px.x()), cy = static_cast<int>(px.y());
  std::vector<float> f(kFeatureDim, 0.0f);
  std::vector<int> hist(30, 0);
  long long sc = 0, ss = 0, s1 = 0, s2 = 0;
  int count = 0;
  for (int y = std::max(0, cy - 7); y <= std::min(bgr.rows - 1, cy + 7); ++y) {
    for (int x = std::max(0, cx - 7); x <= std::min(bgr.cols - 1, cx + 7); ++x) {
      const cv::Vec3b p = hsv.at<cv::Vec3b>(y, x);
      const int h = p[0], s = p[1];
      ++hist[h / 12];
      ++hist[15 + s * 15 / 256];
      const double a = 2.0 * M_PI * h / 180.0;
      sc += std::lround(std::cos(a) * 1024);
      ss += std::lround(std::sin(a) * 1024);
      s1 += s;
      s2 += s * s;
      ++count;
    }
  }
  for (int b = 0; b < 30; ++b) f[b] = static_cast<float>(hist[b]) / static_cast<float>(count);
  const double mc = sc / (1024.0 * count), ms = ss / (1024.0 * count);
  f[30] = static_cast<float>(1.0 - std::sqrt(mc * mc + ms * ms));
  const double mean = static_cast<double>(s1) / count;
  f[31] = static_cast<float>((static_cast<double>(s2) / count - mean * mean) / (255.0 * 255.0));
  f[32] = std::abs(normal.dot(up));
  f[33] = px.x() / bgr.cols;
  f[34] = px.y() / bgr.rows;
  return f;
}

TEST(FeaturesTest, MatchesBruteForceIncludingBorders) {
  std::mt19937 rng(3);
  for (auto [w, h] : std::vector<std::pair<int, int>>{{15, 15}, {16, 40}, {120, 70}, {301, 33}}) {
    cv::Mat img(h, w, CV_8UC3);
    cv::randu(img, 0, 256);
    std::uniform_real_distribution<float> uu(0.0f, static_cast<float>(w) - 1e-3f),
        vv(0.0f, static_cast<float>(h) - 1e-3f), nn(-1.0f, 1.0f);
    std::vector<Eigen::Vector2f> px = {{0, 0}, {w - 0.5f, 0}, {0, h - 0.5f}, {w - 0.01f, h - 0.01f},
                                       {w / 2.0f, 0.2f}, {3.7f, h / 2.0f}};
    for (int i = 0; i < 200; ++i) px.emplace_back(uu(rng), vv(rng));
    // Rows far apart (gaps wider than a window) and one crowded row.
    for (int i = 0; i < 10; ++i) px.emplace_back(uu(rng), 1.5f);
    // Three crowded rows (the window slides column by column, repeated columns included) in a
    // shuffled order, so rows are not visited in input order.
    for (int i = 0; i < 300; ++i) px.emplace_back(uu(rng), static_cast<float>(i % 3) * (h - 1) / 2.0f + 0.3f);
    std::shuffle(px.begin() + 6, px.end(), rng);
    std::vector<Eigen::Vector3f> normals;
    for (size_t i = 0; i < px.size(); ++i) {
      Eigen::Vector3f n(nn(rng), nn(rng), nn(rng));
      normals.push_back(i % 7 == 0 ? Eigen::Vector3f::Zero() : Eigen::Vector3f(n.normalized()));
    }
    const Eigen::Vector3f up(0, -1, 0);
    auto got = ComputePointFeatures(img, px, normals, up);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    ASSERT_EQ(got->size(), px.size() * kFeatureDim);
    for (size_t i = 0; i < px.size(); ++i) {
      const auto want = BruteForce(img, px[i], normals[i], up);
      for (int d = 0; d < kFeatureDim; ++d) {
        ASSERT_NEAR((*got)[i * kFeatureDim + d], want[d], 1e-6f)
            << w << "x" << h << " point " << i << " (" << px[i].transpose() << ") dim " << d;
      }
      float hue_sum = 0, sat_sum = 0;
      for (int b = 0; b < 15; ++b) {
        hue_sum += (*got)[i * kFeatureDim + b];
        sat_sum += (*got)[i * kFeatureDim + 15 + b];
      }
      EXPECT_NEAR(hue_sum, 1.0f, 1e-5f);
      EXPECT_NEAR(sat_sum, 1.0f, 1e-5f);
    }
  }
}

TEST(FeaturesTest, HueVarianceWrapsAround) {
  // Left half hue 178, right half hue 1 (both red): circularly close, linearly 177 apart.
  cv::Mat hsv(20, 20, CV_8UC3);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 20; ++x) hsv.at<cv::Vec3b>(y, x) = cv::Vec3b(x < 10 ? 178 : 1, 200, 200);
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const std::vector<Eigen::Vector2f> px = {{10.0f, 10.0f}};
  const std::vector<Eigen::Vector3f> normals = {{0, -1, 0}};
  auto f = ComputePointFeatures(bgr, px, normals, Eigen::Vector3f(0, -1, 0));
  ASSERT_TRUE(f.ok());
  EXPECT_LT((*f)[feature_index::kHueVar], 0.01f);
  EXPECT_GT((*f)[feature_index::kHueHist + 0] + (*f)[feature_index::kHueHist + 14], 0.99f);
  EXPECT_FLOAT_EQ((*f)[feature_index::kCosVertical], 1.0f);
  // Opposite hues (0 and 90) give a large circular variance.
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 20; ++x) hsv.at<cv::Vec3b>(y, x) = cv::Vec3b((x % 2) ? 90 : 0, 200, 200);
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  f = ComputePointFeatures(bgr, px, normals, Eigen::Vector3f(0, -1, 0));
  ASSERT_TRUE(f.ok());
  EXPECT_GT((*f)[feature_index::kHueVar], 0.9f);
}

TEST(FeaturesTest, BadInputIsAnError) {
  const Eigen::Vector3f up(0, -1, 0);
  const std::vector<Eigen::Vector2f> px = {{1, 1}};
  const std::vector<Eigen::Vector3f> n = {{0, 1, 0}};
  auto small = ComputePointFeatures(cv::Mat(14, 30, CV_8UC3, cv::Scalar(0)), px, n, up);
  EXPECT_EQ(small.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(small.status().message().find("30x14"), std::string::npos);
  const cv::Mat img(20, 20, CV_8UC3, cv::Scalar(9));
  const std::vector<Eigen::Vector2f> outside = {{1, 1}, {20.0f, 3}};
  const std::vector<Eigen::Vector3f> n2 = {{0, 1, 0}, {0, 1, 0}};
  auto out = ComputePointFeatures(img, outside, n2, up);
  EXPECT_NE(out.status().message().find("pixel 1"), std::string::npos);
  EXPECT_FALSE(ComputePointFeatures(img, px, n2, up).ok());  // mismatched lengths
  EXPECT_FALSE(ComputePointFeatures(img, px, n, Eigen::Vector3f(0, 2, 0)).ok());
  auto none = ComputePointFeatures(img, {}, {}, up);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
}

}  // namespace
}  // namespace ul::frontend

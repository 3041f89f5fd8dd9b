// Compares the Highway Gaussian smoothing kernel with its scalar reference on every compiled
// target (same IEEE operations in the same order: the results must be bit-equal), and the
// reference with OpenCV's GaussianBlur (same taps, BORDER_REFLECT_101) within float rounding.
#include "kernels/gaussian_smooth.h"

#include <cstring>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "hwy/tests/hwy_gtest.h"

namespace ul::kernels {
namespace {

class GaussianSmoothTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(GaussianSmoothTest);

cv::Mat RandomBgr(int width, int height, std::mt19937* rng) {
  cv::Mat img(height, width, CV_8UC3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < 3 * width; ++x) img.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(byte(*rng));
  }
  return img;
}

std::vector<float> Taps(size_t radius, std::mt19937* rng) {
  std::uniform_real_distribution<float> tap(0.01f, 1.0f);
  std::vector<float> taps(2 * radius + 1);
  for (auto& t : taps) t = tap(*rng);
  return taps;
}

TEST_P(GaussianSmoothTest, MatchesScalarReference) {
  std::mt19937 rng(11);
  // Widths straddle every vector width (3 * width values per row in the vertical pass); radii
  // beyond the image size reflect more than once.
  for (int width : {1, 2, 5, 7, 16, 17, 33, 100}) {
    for (int height : {1, 2, 4, 9}) {
      for (size_t radius : {0, 1, 3, 6}) {
        const cv::Mat img = RandomBgr(width, height, &rng);
        const std::vector<float> taps = Taps(radius, &rng);
        const size_t stride = static_cast<size_t>(width) + 3;  // a plane stride wider than the row
        std::vector<float> want(3 * stride * height, -1.0f), got(3 * stride * height, -1.0f);
        float* const want_planes[3] = {want.data(), want.data() + stride * height, want.data() + 2 * stride * height};
        float* const got_planes[3] = {got.data(), got.data() + stride * height, got.data() + 2 * stride * height};
        SmoothInterleaved3ToPlanesRef(img.data, img.step, width, height, taps.data(), radius, want_planes, stride);
        SmoothInterleaved3ToPlanes(img.data, img.step, width, height, taps.data(), radius, got_planes, stride);
        // Bit equality (the padding past each row included: neither may write there).
        ASSERT_EQ(std::memcmp(want.data(), got.data(), want.size() * sizeof(float)), 0)
            << width << "x" << height << " radius " << radius;
        EXPECT_EQ(got[width], -1.0f);
      }
    }
  }
}

TEST(GaussianSmoothReferenceTest, AgreesWithOpenCvGaussianBlur) {
  std::mt19937 rng(3);
  for (const double sigma : {0.5, 0.8, 2.0}) {
    for (auto [width, height] : std::vector<std::pair<int, int>>{{1, 1}, {3, 2}, {40, 31}, {97, 64}}) {
      const cv::Mat img = RandomBgr(width, height, &rng);
      const int ksize = cvRound(sigma * 4 * 2 + 1) | 1;  // OpenCV's rule for float images
      const cv::Mat kernel = cv::getGaussianKernel(ksize, sigma, CV_32F);
      const size_t radius = static_cast<size_t>(ksize / 2);
      cv::Mat planes[3];
      for (auto& p : planes) p.create(height, width, CV_32F);
      float* const out[3] = {planes[0].ptr<float>(), planes[1].ptr<float>(), planes[2].ptr<float>()};
      SmoothInterleaved3ToPlanesRef(img.data, img.step, width, height, kernel.ptr<float>(), radius, out, width);
      cv::Mat converted, want;
      img.convertTo(converted, CV_32FC3);
      cv::GaussianBlur(converted, want, cv::Size(ksize, ksize), sigma, sigma, cv::BORDER_REFLECT_101);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
          for (int c = 0; c < 3; ++c) {
            ASSERT_NEAR(planes[c].at<float>(y, x), want.at<cv::Vec3f>(y, x)[c], 2e-3f)
                << "sigma " << sigma << " " << width << "x" << height << " at " << x << "," << y << " c" << c;
          }
        }
      }
    }
  }
}

TEST(GaussianSmoothReferenceTest, Reflect101) {
  EXPECT_EQ(Reflect101(-1, 5), 1u);
  EXPECT_EQ(Reflect101(-2, 5), 2u);
  EXPECT_EQ(Reflect101(5, 5), 3u);
  EXPECT_EQ(Reflect101(6, 5), 2u);
  EXPECT_EQ(Reflect101(-7, 3), 1u);  // -7 -> 7 -> -3 -> 3 -> 1
  EXPECT_EQ(Reflect101(4, 1), 0u);
  EXPECT_EQ(Reflect101(2, 2), 0u);
}

}  // namespace
}  // namespace ul::kernels

// engine/frontend/features.h
// Front end step 4 (SPEC section 2.4, Table 2 of Posner et al. 2009): one raw 35-d feature vector
// per projected laser point from the 15x15 pixel window around it and its plane normal.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "engine/status.h"

namespace ul::frontend {

/// Feature layout (Table 2 order), one row per point, row-major float:
///   [0, 15)  hue histogram: OpenCV 8-bit HSV hue h in 0..179, bin h / 12; sums to 1
///   [15, 30) saturation histogram: s in 0..255, bin s * 15 / 256; sums to 1
///   30       hue variance, circular (hue is an angle, 0 and 179 are neighbours):
///            1 - |mean of (cos, sin)(2 pi h / 180)|, in [0, 1]; cos and sin are taken from
///            tables rounded to multiples of 1/1024 (kHueTrigScale) so window sums are exact integers
///   31       saturation variance of s / 255 (population variance), in [0, 0.25]
///   32       |cos| of the angle between the point's normal and the vertical axis (0 for a zero
///            normal, i.e. a point without a valid normal)
///   33, 34   u / image width, v / image height (the projected pixel, raw float)
/// The window is the 15x15 block centred on pixel (floor(u), floor(v)) clipped to the image; the
/// histograms and variances are over the pixels inside. Raw values: standardisation is learned.
inline constexpr int kFeatureDim = 35;
inline constexpr int kHueBins = 15;
inline constexpr int kSatBins = 15;
inline constexpr int kWindow = 15;
inline constexpr int kHueTrigScale = 1024;
namespace feature_index {
inline constexpr int kHueHist = 0, kSatHist = 15, kHueVar = 30, kSatVar = 31, kCosVertical = 32,
                     kU = 33, kV = 34;
}

/// Computes the features of `pixels` (u, v inside the image) with normals `normals` (unit or
/// zero; same length), `up` the unit vertical axis in the normals' frame. The image is BGR
/// CV_8UC3 of at least 15x15 pixels. Returns pixels.size() * 35 floats.
/// Cost: an O(W) pass per row the windows touch (vertical running column sums), then per point
/// about min(2 * gap to the previous point of its row, 15) column updates (the window slides
/// along the row).
/// kInvalidArgument for a small/empty/wrong-type image, mismatched lengths, a pixel outside the
/// image (names its index) or a non-unit `up`. Thread-safe; single-threaded.
Result<std::vector<float>> ComputePointFeatures(const cv::Mat& bgr,
                                                std::span<const Eigen::Vector2f> pixels,
                                                std::span<const Eigen::Vector3f> normals,
                                                const Eigen::Vector3f& up);

}  // namespace ul::frontend

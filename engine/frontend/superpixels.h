// engine/frontend/superpixels.h
// Front end step 1 (SPEC section 2.1): Felzenszwalb-Huttenlocher graph segmentation of the colour
// image into superpixels (Felzenszwalb & Huttenlocher 2004, IJCV, section 4), plus their adjacency.
// Fast path: SIMD smoothing and edge weights, a radix sort of the float weights' bit patterns
// (optionally truncated to fewer mantissa bits) as one scatter into top-digit buckets that are
// finished and merged one at a time in cache, flat union-find with path halving (the finds of four
// edges issued together), and a min-size pass over only the edges that can still merge.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <utility>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/status.h"
#include "kernels/edge_weights.h"

namespace ul::frontend {

struct SuperpixelConfig {
  double sigma = 0.8;          ///< Gaussian smoothing before weighting (pixels), as FH and OpenCV
  float k = 400.0f;            ///< FH scale constant: merge threshold Int(C) + k / |C|
  int min_size = 80;           ///< components smaller than this (pixels) are merged away
  /// Low mantissa bits cleared from each float weight before sorting and merging (0..23). 0 is
  /// the exact float algorithm (3 radix passes); 9 keeps 14 significant bits (relative error
  /// < 6.1e-5) and needs 2 passes. Its partition's Rand index against the exact one is > 0.99 on
  /// the KITTI frames (tests/engine/frontend/superpixels_test.cc, bench/RESULTS.md).
  int weight_drop_bits = 9;
};

/// The first field of `config` out of range, in field order: sigma in [0, 100], k finite and > 0,
/// min_size >= 0, weight_drop_bits in [0, 23]; nullopt when all are valid. ComputeSuperpixels
/// and the learn config parser (engine/learn/config.cc) both check with this.
std::optional<ConfigProblem> ValidateSuperpixelConfig(const SuperpixelConfig& config);

/// A weight with its `drop_bits` low mantissa bits cleared (truncation towards zero): the weight
/// the segmentation sorts and merges by.
float TruncateWeight(float weight, int drop_bits);

/// One edge of the 8-connected grid graph, in generation order (see BuildGridEdges).
struct GridEdge {
  uint32_t a, b;  ///< pixel indices (row-major)
  float weight;   ///< Euclidean distance of the smoothed BGR colours (0..441.7)
};

struct Superpixels {
  cv::Mat labels;          ///< CV_32S, same size as the image, 0..count-1, numbered in raster
                           ///< order of first pixel
  int count = 0;           ///< number of superpixels
  std::vector<int> size_px;  ///< pixels per superpixel
  /// Pairs (s, t), s < t, of superpixels that share a border pixel (8-neighbourhood), sorted.
  std::vector<std::pair<int, int>> adjacency;
};

/// Gaussian smoothing as FH prescribes: BGR -> CV_32FC3 (0..255), blurred by sigma with OpenCV's
/// GaussianBlur kernel for float images (size cvRound(8 sigma + 1) | 1, BORDER_REFLECT_101), by
/// the SIMD separable filter kernels::SmoothInterleaved3ToPlanes (the values ComputeSuperpixels
/// uses, bit for bit). kInvalidArgument for a non-CV_8UC3 or empty image, or a sigma outside
/// ValidateSuperpixelConfig's range.
Result<cv::Mat> SmoothForSegmentation(const cv::Mat& bgr, double sigma);

/// The grid graph of a smoothed CV_32FC3 image in generation order: pixels in raster order, and
/// for each the edges to its right, lower, lower-right and lower-left neighbours (those that
/// exist). This order is the tie-break of the segmentation (stable by weight). For tests and
/// references; the fast path never materialises this list. Weights are kernels::EdgeWeightScalar,
/// bit-equal to the SIMD kernel the fast path uses.
std::vector<GridEdge> BuildGridEdges(const cv::Mat& smoothed);

/// Segments a BGR (CV_8UC3) image. The partition equals the textbook algorithm run on
/// BuildGridEdges' float weights, truncated by TruncateWeight(w, weight_drop_bits), sorted stably
/// by weight: edges in that order merge components
/// C1 != C2 when w <= min(Int(C1) + k/|C1|, Int(C2) + k/|C2|) (float arithmetic), then a second
/// pass over the same order merges any edge with an endpoint component smaller than min_size.
/// kInvalidArgument for an empty or non-CV_8UC3 image or a bad config (ValidateSuperpixelConfig).
/// Thread-safe; single-threaded. Keeps its image and edge buffers (~100 bytes per pixel) in a
/// thread_local workspace between calls, so repeated calls allocate little beyond the result.
Result<Superpixels> ComputeSuperpixels(const cv::Mat& bgr, const SuperpixelConfig& config);

/// Labels (raster-ordered, 0..n-1) and adjacency of a per-pixel component id image (CV_32S of
/// arbitrary ids), by the same rules as ComputeSuperpixels' result, for partitions made
/// elsewhere (references, tests).
Superpixels RelabelAndAdjacency(const cv::Mat& component_ids);

/// Rand index between two label images of equal size (fraction of pixel pairs on which they
/// agree about "same segment"). 1 for identical partitions.
double RandIndex(const cv::Mat& labels_a, const cv::Mat& labels_b);

}  // namespace ul::frontend

// engine/frontend/superpixels.h
// Front end step 1 (SPEC section 2.1): Felzenszwalb-Huttenlocher graph segmentation of the colour
// image into superpixels (Felzenszwalb & Huttenlocher 2004, IJCV, section 4), plus their adjacency.
// Fast path: integer-quantised edge weights, counting sort, flat union-find with path halving.
#pragma once

#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "engine/status.h"
#include "kernels/edge_weights.h"

namespace ul::frontend {

struct SuperpixelConfig {
  double sigma = 0.8;          ///< Gaussian smoothing before weighting (pixels), as FH and OpenCV
  float k = 400.0f;            ///< FH scale constant: merge threshold Int(C) + k / |C|
  int min_size = 80;           ///< components smaller than this (pixels) are merged away
  /// Edge weights (Euclidean distance of smoothed 0..255 BGR, at most 441.7) are rounded to
  /// multiples of 1/weight_scale so they can be counting-sorted. 16 keeps the partition within
  /// a Rand index of ~0.999 of the float-weight one (see bench/RESULTS.md).
  int weight_scale = 16;
};

/// One edge of the 8-connected grid graph, in generation order (see BuildGridEdges).
struct GridEdge {
  uint32_t a, b;     ///< pixel indices (row-major), a < b
  uint32_t weight_q; ///< quantised weight: round(distance * weight_scale)
};

struct Superpixels {
  cv::Mat labels;          ///< CV_32S, same size as the image, 0..count-1, numbered in raster
                           ///< order of first pixel
  int count = 0;           ///< number of superpixels
  std::vector<int> size_px;  ///< pixels per superpixel
  /// Pairs (s, t), s < t, of superpixels that share a border pixel (8-neighbourhood), sorted.
  std::vector<std::pair<int, int>> adjacency;
};

/// Gaussian smoothing as FH prescribes: BGR -> CV_32FC3 (0..255), blurred by sigma (OpenCV's
/// separable SIMD filter, kernel size from sigma). kInvalidArgument for a non-CV_8UC3 or empty image.
Result<cv::Mat> SmoothForSegmentation(const cv::Mat& bgr, double sigma);

/// The grid graph of a smoothed CV_32FC3 image in generation order: direction-major, first every
/// edge to the right neighbour (pixels in raster order), then to the lower, the lower-right and the
/// lower-left neighbour (those that exist). This order is the tie-break of the segmentation (stable
/// by weight). For tests and references; the fast path never materialises this list.
std::vector<GridEdge> BuildGridEdges(const cv::Mat& smoothed, int weight_scale);

/// Quantised weight of the edge between two smoothed BGR pixels; the one formula that the fast
/// path (kernels/edge_weights.h, SIMD) and BuildGridEdges share.
inline uint32_t QuantiseWeight(const float* p, const float* q, float weight_scale) {
  return kernels::EdgeWeightScalar(p[0] - q[0], p[1] - q[1], p[2] - q[2], weight_scale);
}

/// Segments a BGR (CV_8UC3) image. The partition equals the textbook algorithm run on
/// BuildGridEdges' weights sorted stably by weight: edges in that order merge components C1 != C2
/// when w <= min(Int(C1) + k/|C1|, Int(C2) + k/|C2|) (w, Int in distance units, i.e. weight_q /
/// weight_scale), then a second pass over the same order merges any edge with an endpoint
/// component smaller than min_size. kInvalidArgument for an empty or non-CV_8UC3 image or bad config.
/// Thread-safe (no shared state); single-threaded.
Result<Superpixels> ComputeSuperpixels(const cv::Mat& bgr, const SuperpixelConfig& config);

/// Labels (raster-ordered, 0..n-1) and adjacency of a per-pixel component id image (CV_32S of
/// arbitrary ids): the final pass of ComputeSuperpixels, public so references share it.
Superpixels RelabelAndAdjacency(const cv::Mat& component_ids);

/// Rand index between two label images of equal size (fraction of pixel pairs on which they
/// agree about "same segment"). 1 for identical partitions.
double RandIndex(const cv::Mat& labels_a, const cv::Mat& labels_b);

}  // namespace ul::frontend

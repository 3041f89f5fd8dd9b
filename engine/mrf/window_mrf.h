// engine/mrf/window_mrf.h
// Builds the joint spatio-temporal MRF of one window of W frames (paper Sect. 6.1, Fig. 6;
// SPEC section 5) from plain per-frame inputs: patch posteriors (eq. 20), spatial patch edges
// (eqs. 21-22) and temporal patch links (temporal_links.h, Potts).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <utility>
#include <vector>

#include "engine/mrf/pairwise_model.h"
#include "engine/mrf/temporal_links.h"
#include "engine/status.h"

namespace ul::mrf {

/// One frame of the window, oldest first.
struct WindowFrame {
  int32_t num_patches = 0;
  std::span<const float> posteriors;  ///< num_patches x K, row per patch: p(C^k | z)
  std::span<const std::pair<int32_t, int32_t>> spatial_edges;  ///< patch pairs within the frame
  /// Empty: the paper's model, every w_p = 1. Otherwise one weight w_p >= 0 per patch
  /// (potentials.h, PatchWeights): patch p's unary is w_p (1 - p(C^k | z)), and each edge between
  /// patches a and b (spatial or temporal, w = 1 in a frame without weights) costs
  /// PairScaleOfLevel(PairScaleLevel(w_a, w_b)) times its matrix.
  std::span<const float> patch_weights = {};
};

/// Links between frame `later` and frame `earlier` of the window (indices into the frames).
struct WindowLinks {
  int32_t earlier = 0;
  int32_t later = 1;
  std::span<const PatchLink> links;
  /// Empty: every link costs the full temporal matrix (the paper's Potts). Otherwise one scale
  /// in [0, 1] per link (potentials.h, TemporalTerm): the link costs TemporalScaleStep(scale) /
  /// kTemporalScaleSteps times the temporal matrix, and is left out when that is 0.
  std::span<const float> scales = {};
};

/// The K x K cost matrices, already weighted: SpatialCostMatrix(.., lambda_s) and
/// TemporalPottsMatrix(K, lambda_t) (potentials.h).
struct WindowPotentials {
  std::vector<float> spatial;
  std::vector<float> temporal;
};

struct WindowMrf {
  PairwiseModel model;
  /// Node of patch p of frame f: frame_begin[f] + p; frame_begin has W + 1 entries. Nodes are
  /// numbered frame by frame, so TRW-S's monotone chains run through the window in time order.
  std::vector<int32_t> frame_begin;
  size_t num_spatial_edges = 0;
  size_t num_temporal_edges = 0;  ///< links in the MRF (scaled-to-0 links are not)
  int32_t node(int32_t frame, int32_t patch) const { return frame_begin[frame] + patch; }
};

/// kInvalidArgument naming the frame and patch for: posteriors of the wrong size or not a
/// distribution, edges or links naming missing patches or frames, matrices not K x K, scales
/// not one per link, patch weights not one per patch or not finite and >= 0.
/// Duplicate spatial edges are kept once; self edges are rejected.
Result<WindowMrf> BuildWindowMrf(std::span<const WindowFrame> frames,
                                 std::span<const WindowLinks> temporal,
                                 const WindowPotentials& potentials, int num_classes);

/// Writes the window's model as a UAI MARKOV file (uai.h), e.g. for `label --dump-mrf`.
Status WriteWindowUai(const WindowMrf& window, const std::filesystem::path& path);

}  // namespace ul::mrf

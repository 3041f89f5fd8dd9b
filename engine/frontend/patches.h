// engine/frontend/patches.h
// Front end step 3 (SPEC section 2.3): patches = plane segments subdivided by superpixels (the
// MRF nodes of Posner et al. 2009, Sect. 4), and their spatial adjacency.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/frontend/superpixels.h"
#include "engine/status.h"

namespace ul::frontend {

struct PatchConfig {
  int min_points = 5;  ///< a (segment, superpixel) group with fewer laser points is dropped
};

/// The field of `config` out of range (min_points >= 1), or nullopt when valid. BuildPatches and
/// the learn config parser (engine/learn/config.cc) both check with this.
std::optional<ConfigProblem> ValidatePatchConfig(const PatchConfig& config);

struct Patch {
  std::vector<uint32_t> points;  ///< indices into the points given to BuildPatches (CameraView)
  int superpixel = -1;           ///< its superpixel (label in Superpixels::labels)
  int plane_segment = -1;        ///< its plane segment (index into PlaneResult::segments)
  int pixel_support = 0;         ///< pixels of its superpixel (the patch's image support)
  Eigen::Vector2f centroid_px = Eigen::Vector2f::Zero();    ///< mean (u, v) of its points
  Eigen::Vector3f centroid_cam0 = Eigen::Vector3f::Zero();  ///< mean camera-0 xyz, metres
};

struct PatchResult {
  /// Ordered by superpixel, then plane segment.
  std::vector<Patch> patches;
  /// Per input point: its patch, or -1 when dropped.
  std::vector<int32_t> patch_of_point;
  /// Spatial edges (i < j, sorted): superpixels of i and j adjacent, or the same superpixel.
  std::vector<std::pair<int, int>> edges;
  /// Drop reasons, counted: every input point is in exactly one patch or counted here.
  size_t dropped_small_patch = 0;  ///< its (segment, superpixel) group had < min_points points
};

/// Sorts `edges` ascending as std::sort does (by first, then second), for pairs whose members
/// all lie in [0, num_nodes): two stable counting passes (by second, then by first). Cost:
/// O(edges + num_nodes) against std::sort's O(edges log edges) (~28k KITTI edges, whose std::sort
/// was about half of BuildPatches' 1.8 ms by a profile; 0.77 ms with this and the per-patch sorts
/// dropped, bench/RESULTS.md "classification stage"). kInvalidArgument when a member is outside
/// [0, num_nodes), naming the edge.
Status SortEdgesByCounting(std::vector<std::pair<int, int>>* edges, int num_nodes);

/// Groups points by (plane segment, superpixel at pixel (floor(u), floor(v))). `pixels`,
/// `xyz_cam0` and `segment` are per point and of equal length; segments are >= 0.
/// kInvalidArgument for mismatched lengths, a pixel outside the label image (names its index),
/// a negative segment or a bad config (ValidatePatchConfig). Deterministic; single-threaded.
Result<PatchResult> BuildPatches(const Superpixels& superpixels,
                                 std::span<const Eigen::Vector2f> pixels,
                                 std::span<const Eigen::Vector3f> xyz_cam0,
                                 std::span<const int32_t> segment, const PatchConfig& config);

}  // namespace ul::frontend

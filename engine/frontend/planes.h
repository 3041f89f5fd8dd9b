// engine/frontend/planes.h
// Front end step 2 (SPEC section 2.2): plane segmentation of a lidar point cloud after Weingarten,
// Gruener & Siegwart 2003: cubic cells, an MLESAC plane per cell (Torr & Zisserman 2000), least
// squares refinement on the inliers, union-find merging of neighbouring cells with similar planes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/status.h"

namespace ul::frontend {

struct PlaneConfig {
  float cell_size_m = 0.75f;      ///< edge of the cubic cells
  int min_cell_points = 6;        ///< fewer points: the cell is non-planar without a fit
  int max_iterations = 40;        ///< MLESAC hypotheses per cell at most (adaptive stop at 99%)
  int max_scoring_points = 48;    ///< hypotheses are scored on at most this many cell points
  float noise_sigma_m = 0.03f;    ///< inlier noise (MLESAC's Gaussian); inliers within 3 sigma
  float min_inlier_fraction = 0.6f;  ///< a cell is planar when this share of its points are inliers
  float max_rms_m = 0.05f;        ///< ... and the refined fit's inlier RMS is at most this
  float merge_angle_deg = 10.0f;  ///< neighbouring planar cells merge below this normal angle
  float merge_offset_m = 0.10f;   ///< ... when each centroid lies this close to the other's plane
  uint32_t seed = 1;              ///< MLESAC sampling seed (results are deterministic per seed)
};

/// The first field of `config` out of range, in field order: cell_size_m finite and > 0,
/// min_cell_points >= 3, max_iterations >= 1, max_scoring_points in [3, 256], noise_sigma_m > 0,
/// min_inlier_fraction in (0, 1], max_rms_m > 0, merge_angle_deg in [0, 90], merge_offset_m >= 0
/// (any seed); nullopt when all are valid. SegmentPlanes and the learn config parser
/// (engine/learn/config.cc) both check with this.
std::optional<ConfigProblem> ValidatePlaneConfig(const PlaneConfig& config);

/// One connected region: a merged set of planar cells (a plane), or a connected set of
/// non-planar cells.
struct PlaneSegment {
  bool planar = false;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  ///< planar: unit, facing the origin
  float offset_m = 0.0f;    ///< planar: normal . x + offset_m = 0 on the plane
  int num_points = 0;
  int num_cells = 0;
};

struct PlaneResult {
  /// Per input point: its segment (index into `segments`); every point has one.
  std::vector<int32_t> segment;
  /// Per input point: unit normal, facing the origin (the sensor). Planar segment's normal for
  /// points of planar cells, else the PCA normal of its cell (or of the cell and its 26
  /// neighbours when the cell alone is degenerate); zero when even that is degenerate
  /// (`normal_valid` = 0). Never NaN.
  std::vector<Eigen::Vector3f> normal;
  std::vector<uint8_t> normal_valid;  ///< per point: 1 if `normal` is a unit vector
  std::vector<uint8_t> inlier;        ///< per point: 1 if within 3 sigma of its cell's plane
  std::vector<PlaneSegment> segments;
  int num_cells = 0;
  int num_planar_cells = 0;
};

/// Segments `points` (any metric frame, metres; the in-view camera-0 points in the pipeline).
/// The cell grid covers the points within 1 km of the origin on every axis; points beyond (no
/// lidar return, damaged data) are kept in its border cells. Empty input gives an empty result.
/// kInvalidArgument for a non-finite point (names its index), a bad config (ValidatePlaneConfig),
/// or a grid of more than 2^40 cells. Deterministic; single-threaded.
Result<PlaneResult> SegmentPlanes(std::span<const Eigen::Vector3f> points, const PlaneConfig& config);

/// Least-squares plane through points (PCA): unit normal (smallest eigenvector of the scatter),
/// centroid, and the two smallest eigenvalues (m^2, per point). false when fewer than 3 points.
bool FitPlanePca(std::span<const Eigen::Vector3f> points, Eigen::Vector3f* normal,
                 Eigen::Vector3f* centroid, float* smallest_eigenvalue, float* middle_eigenvalue);

}  // namespace ul::frontend

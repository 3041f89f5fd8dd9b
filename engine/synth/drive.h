// engine/synth/drive.h
// The ego drive of the synthetic city (issue 3): a route along the street grid's right-hand lane
// with turns (circular arcs) at intersections, KITTI-like speed (8-12 m/s), one pose per 0.1 s;
// plus drifting odometry for testing temporal linking (paper Sect. 6) against imperfect poses.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/synth/world.h"

namespace ul::synth {

/// The vehicle (body frame: x forward, y left, z up; origin on the ground under the lidar).
struct BodyPose {
  double time_s = 0.0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  ///< world metres
  double yaw_rad = 0.0;    ///< heading, counter-clockwise from +x
  double speed_mps = 0.0;
};

/// World <- body transform of a pose (flat ground, no roll or pitch).
Eigen::Matrix4d WorldFromBody(const BodyPose& pose);

/// Plans a drive of `frames` poses, `dt_s` apart, on the inner streets of `grid`. Deterministic in
/// `seed`. At each intersection the route goes straight, left or right (never off the inner grid).
std::vector<BodyPose> PlanDrive(const StreetGrid& grid, int frames, double dt_s, uint64_t seed);

/// Odometry with drift: each step's true relative motion gets a multiplicative error, translation
/// sigma = noise * step length per axis, heading sigma = noise * 0.02 rad per metre travelled; the
/// errors accumulate. Input and output: T_world_cam0 per frame (output frame 0 equals input
/// frame 0). noise = 0 returns the input unchanged.
std::vector<Eigen::Matrix4d> DriftingPoses(const std::vector<Eigen::Matrix4d>& T_world_cam0, double noise,
                                           uint64_t seed);

}  // namespace ul::synth

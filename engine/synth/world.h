// engine/synth/world.h
// Procedural city of the synthetic generator (issue 3): a grid of streets (tarmac, kerbs,
// pavements, grass verges) around blocks of buildings (smooth and textured walls), parks (grass,
// dirt paths, trees, hedges), parked and moving vehicles; every triangle tagged with a material
// and so a paper7 class. Seeded: one seed, one city.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/synth/materials.h"
#include "engine/synth/mesh.h"

namespace ul::synth {

/// Street centrelines: streets along x at y = y_m[j], along y at x = x_m[i]. The drive uses the
/// inner lines only (indices 1 .. size-2), so the outer blocks always frame the view.
struct StreetGrid {
  std::vector<float> x_m;            ///< increasing
  std::vector<float> y_m;            ///< increasing
  float road_half_width_m = 5.5f;    ///< centreline to kerb
  float lane_offset_m = 1.7f;        ///< centreline to the middle of the right-hand lane
  float kerb_height_m = 0.12f;
};

/// A car that drives along one street line at constant speed (wrapping at the city's ends).
struct TrafficCar {
  int axis = 0;            ///< 0: along x (on y = y_m[line]), 1: along y (on x = x_m[line])
  int line = 1;
  int direction = 1;       ///< +1 or -1 along the axis
  float start_m = 0.0f;    ///< coordinate along the axis at t = 0
  float speed_mps = 10.0f;
  VehicleKind kind = VehicleKind::kCar;
  uint16_t paint_material = 0;
};

struct World {
  TriangleMesh mesh;                 ///< static geometry
  std::vector<Material> materials;   ///< indexed by TriangleMesh::material
  StreetGrid streets;
  std::vector<TrafficCar> traffic;
  uint16_t car_glass_material = 0;
  uint16_t tyre_material = 0;
  uint64_t seed = 0;
};

/// Builds the city of `seed`. Deterministic; a few hundred thousand triangles.
World GenerateWorld(uint64_t seed);

/// Where traffic car `car` is at `time_s`: centre on the ground and heading.
void TrafficPose(const World& world, const TrafficCar& car, double time_s, float* x, float* y,
                 float* yaw_rad);

/// Moving vehicles at `time_s` as a mesh over the world's materials. Cars whose centre is within
/// `clear_radius_m` of `ego_xy` are left out (the ego car would drive through them).
TriangleMesh TrafficMesh(const World& world, double time_s, const Eigen::Vector2f& ego_xy,
                         float clear_radius_m = 9.0f);

}  // namespace ul::synth

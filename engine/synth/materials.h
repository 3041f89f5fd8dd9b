// engine/synth/materials.h
// Materials of the synthetic city (issue 3): each primitive carries one, which fixes its paper7
// class (Table 1 of Posner et al. 2009), its procedural colour texture and its lidar reflectance.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace ul::synth {

/// paper7 raw ids as written into .label files and image_2_labels (data/classmaps/paper7.json).
enum Paper7Id : uint8_t {
  kNothing = 0,  ///< sky / no return
  kGrass = 1,
  kTarmac = 2,  ///< tarmac and pavement (kerbs, markings)
  kDirt = 3,
  kTexturedWall = 4,
  kSmoothWall = 5,
  kFoliage = 6,
  kVehicle = 7,
};
inline constexpr int kNumPaper7Ids = 8;  ///< ids 0..7

/// Procedural texture families.
enum class Pattern : uint8_t {
  kTarmac, kMarking, kPavement, kKerb, kGrass, kDirt, kPlaster, kConcrete, kGlass, kBrick,
  kStone, kLeaves, kBark, kPaint, kCarGlass, kTyre,
};

struct Material {
  uint8_t label = kNothing;          ///< Paper7Id
  Pattern pattern = Pattern::kTarmac;
  Eigen::Vector3f albedo{0.5f, 0.5f, 0.5f};  ///< linear RGB base colour, 0..1
  float reflectance = 0.3f;          ///< lidar reflectance at normal incidence, 0..1
  float dropout = 0.0f;              ///< extra lidar dropout probability (glass)
  float window_spacing_m = 0.0f;     ///< facade window grid; 0 = no windows
  uint32_t seed = 0;                 ///< texture seed (per building, per car, ...)
};

/// Texture colour (linear RGB) of `m` at world point `p` with unit normal `n`. Pure function.
Eigen::Vector3f Albedo(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n);

}  // namespace ul::synth

// engine/mrf/scan_polar.h
// Each lidar point's azimuth, range and slope, as the scalar library and float expressions
// give them, many points at once.
#pragma once

#include <span>

#include "engine/io/kitti.h"

namespace ul::mrf {

/// Per point k, bit for bit what these scalar expressions give (IEEE float, no fused
/// multiply-adds):
///   az[k]    = std::atan2(y, x)
///   range[k] = std::sqrt(x * x + y * y + z * z)
///   slope[k] = rho > 0 ? z / rho : NaN, rho = std::sqrt(x * x + y * y)
/// Highway vectors over the points; the azimuth performs glibc 2.36's atan2f and atanf
/// (fdlibm's algorithm: the quadrant from the signs, atanf of |y / x| by one of five argument
/// reductions and an 11-term polynomial) operation for operation. A vector with a lane outside
/// the common case (x or y zero, x exactly 1, |y / x| below 2^-29 or from 2^25, a non-finite
/// coordinate) takes std::atan2 for all its lanes. Each output holds points.size() floats.
void ScanPolar(std::span<const io::LidarPoint> points, float* az, float* range, float* slope);

}  // namespace ul::mrf

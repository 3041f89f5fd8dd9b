// engine/embree_ray.h
// One Embree 3 ray set up for rtcIntersect1 (origin, direction, range, no hit yet), shared by the
// synthetic city's renderer (engine/synth) and the temporal links (engine/mrf).
#pragma once

#include <embree3/rtcore.h>

#include <Eigen/Core>

namespace ul {

/// A ray from `origin` along `direction` (need not be unit: tfar is then in its units) up to
/// `tfar`, all masks on, hit cleared.
inline RTCRayHit MakeRayHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                            float tfar) {
  RTCRayHit rh;
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = direction.x();
  rh.ray.dir_y = direction.y();
  rh.ray.dir_z = direction.z();
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = tfar;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

}  // namespace ul

// engine/embree_ray.h
// One Embree 3 ray set up for rtcIntersect1 (origin, direction, range, no hit yet), shared by the
// synthetic city's renderer (engine/synth) and the temporal links (engine/mrf), and the same
// for one lane of a 16-ray packet (rtcIntersect16).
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

/// Lane `lane` of a 16-ray packet set up as MakeRayHit does for one ray, and marked valid.
inline void SetRayHit16Lane(RTCRayHit16* rh, int* valid, int lane, const Eigen::Vector3f& origin,
                            const Eigen::Vector3f& direction, float tfar) {
  const RTCRayHit one = MakeRayHit(origin, direction, tfar);
  RTCRay16& r = rh->ray;
  r.org_x[lane] = one.ray.org_x;
  r.org_y[lane] = one.ray.org_y;
  r.org_z[lane] = one.ray.org_z;
  r.dir_x[lane] = one.ray.dir_x;
  r.dir_y[lane] = one.ray.dir_y;
  r.dir_z[lane] = one.ray.dir_z;
  r.tnear[lane] = one.ray.tnear;
  r.tfar[lane] = one.ray.tfar;
  r.time[lane] = one.ray.time;
  r.mask[lane] = one.ray.mask;
  r.id[lane] = unsigned(lane);
  r.flags[lane] = one.ray.flags;
  rh->hit.geomID[lane] = one.hit.geomID;
  rh->hit.instID[0][lane] = one.hit.instID[0];
  valid[lane] = -1;
}

}  // namespace ul

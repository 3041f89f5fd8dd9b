// engine/mrf/voxel_patches.h
// A documented stand-in for the front end's patches (SPEC section 2, step 3) so that temporal
// linking and MRF timing can run on real scans before engine/frontend lands: the camera-visible
// points grouped by cubic voxel of the lidar frame, adjacent voxels joined by spatial edges.
#pragma once

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "engine/io/kitti.h"

namespace ul::mrf {

struct VoxelPatches {
  std::vector<int32_t> patch_of_point;  ///< per point; -1 outside the view or in a small voxel
  std::vector<int32_t> patch_size;      ///< points per patch
  std::vector<std::pair<int32_t, int32_t>> spatial_edges;  ///< voxels sharing a face, edge or corner
  int32_t num_patches() const { return int32_t(patch_size.size()); }
};

/// Groups the points with in_view[k] != 0 by `voxel_m` cubes (lidar frame); voxels with fewer
/// than `min_points` points form no patch. A point with a coordinate that is not finite or lies
/// more than 2^20 - 2 voxels from the origin (about 2,000 km at 2 m: damaged data) is in no
/// voxel. Patch ids follow the first point of each voxel in file order. Deterministic.
VoxelPatches MakeVoxelPatches(std::span<const io::LidarPoint> points,
                              std::span<const uint8_t> in_view, float voxel_m = 2.0f,
                              int min_points = 10);

}  // namespace ul::mrf

// engine/mrf/voxel_patches.cc
// Voxel grouping by hashed integer cell coordinates.
#include "engine/mrf/voxel_patches.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

#include "engine/status.h"

namespace ul::mrf {
namespace {
// 21 bits per axis: a cell and its neighbours have |coordinate| <= kMaxCell + 1 < kOff.
constexpr int64_t kOff = 1 << 20;
constexpr int64_t kMaxCell = kOff - 2;
uint64_t Key(int64_t x, int64_t y, int64_t z) {
  return uint64_t(x + kOff) << 42 | uint64_t(y + kOff) << 21 | uint64_t(z + kOff);
}

// The point's cell coordinate on one axis, or false when it is not finite or beyond kMaxCell
// cells: tested in double before the cast, which would be undefined if it overflowed.
bool CellCoordinate(float v, float voxel_m, int64_t* cell) {
  const float c = std::floor(v / voxel_m);
  if (!(std::abs(double(c)) <= double(kMaxCell))) return false;
  *cell = int64_t(c);
  return true;
}
}  // namespace

VoxelPatches MakeVoxelPatches(std::span<const io::LidarPoint> points,
                              std::span<const uint8_t> in_view, float voxel_m, int min_points) {
  UL_CHECK(in_view.size() == points.size() && voxel_m > 0.0f);
  std::unordered_map<uint64_t, int32_t> cell_of_key;  // key -> cell index
  std::vector<std::array<int64_t, 3>> cell_coord;
  std::vector<int32_t> cell_of_point(points.size(), -1), cell_count;
  for (size_t k = 0; k < points.size(); ++k) {
    int64_t x = 0, y = 0, z = 0;
    if (!in_view[k] || !CellCoordinate(points[k].x, voxel_m, &x) || !CellCoordinate(points[k].y, voxel_m, &y) ||
        !CellCoordinate(points[k].z, voxel_m, &z)) {
      continue;
    }
    auto [it, inserted] = cell_of_key.try_emplace(Key(x, y, z), int32_t(cell_coord.size()));
    if (inserted) {
      cell_coord.push_back({x, y, z});
      cell_count.push_back(0);
    }
    cell_of_point[k] = it->second;
    ++cell_count[it->second];
  }
  VoxelPatches out;
  std::vector<int32_t> patch_of_cell(cell_coord.size(), -1);
  for (size_t c = 0; c < cell_coord.size(); ++c) {
    if (cell_count[c] >= min_points) {
      patch_of_cell[c] = out.num_patches();
      out.patch_size.push_back(cell_count[c]);
    }
  }
  out.patch_of_point.assign(points.size(), -1);
  for (size_t k = 0; k < points.size(); ++k) {
    if (cell_of_point[k] >= 0) out.patch_of_point[k] = patch_of_cell[cell_of_point[k]];
  }
  for (size_t c = 0; c < cell_coord.size(); ++c) {
    const int32_t p = patch_of_cell[c];
    if (p < 0) continue;
    const auto& [x, y, z] = cell_coord[c];
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cell_of_key.find(Key(x + dx, y + dy, z + dz));
          if (it == cell_of_key.end()) continue;
          const int32_t q = patch_of_cell[it->second];
          if (q > p) out.spatial_edges.emplace_back(p, q);
        }
      }
    }
  }
  std::sort(out.spatial_edges.begin(), out.spatial_edges.end());
  return out;
}

}  // namespace ul::mrf

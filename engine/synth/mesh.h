// engine/synth/mesh.h
// Triangle soup with one material per triangle, and the shape builders of the synthetic city
// (boxes, tapered boxes, irregular foliage blobs, car and van shapes). No paper equation.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace ul::synth {

/// Triangles in world coordinates (metres; x east, y north, z up).
struct TriangleMesh {
  std::vector<float> xyz;            ///< 3 floats per vertex
  std::vector<uint32_t> triangles;   ///< 3 vertex indices per triangle
  std::vector<uint16_t> material;    ///< material index per triangle (World::materials)

  size_t num_vertices() const { return xyz.size() / 3; }
  size_t num_triangles() const { return material.size(); }
  uint32_t AddVertex(const Eigen::Vector3f& p);
  void AddTriangle(uint32_t a, uint32_t b, uint32_t c, uint16_t mat);
  /// Quad p0-p1-p2-p3 (in order around its boundary) as two triangles.
  void AddQuad(const Eigen::Vector3f& p0, const Eigen::Vector3f& p1, const Eigen::Vector3f& p2,
               const Eigen::Vector3f& p3, uint16_t mat);
  /// Horizontal rectangle [x0,x1] x [y0,y1] at height z. Empty rectangles add nothing.
  void AddRect(float x0, float y0, float x1, float y1, float z, uint16_t mat);
};

/// Box with a rectangular bottom (half sizes hx, hy, centre `c` on its bottom face, rotated by
/// `yaw_rad` about z) of height h; its top is scaled to (hx*top_scale_x, hy*top_scale_y) and
/// shifted by top_shift_x along the box's x axis (car cabins, van fronts). Side faces take
/// `side_mat`, the top `top_mat`; no bottom face.
void AddTaperedBox(TriangleMesh* mesh, const Eigen::Vector3f& c, float hx, float hy, float h,
                   float yaw_rad, float top_scale_x, float top_scale_y, float top_shift_x,
                   uint16_t side_mat, uint16_t top_mat);

/// Axis-aligned box [x0,x1] x [y0,y1] x [z0,z1], sides `side_mat`, top `top_mat`.
void AddBox(TriangleMesh* mesh, float x0, float y0, float z0, float x1, float y1, float z1,
            uint16_t side_mat, uint16_t top_mat);

/// Irregular closed blob (subdivided icosahedron, radii jittered by `roughness` in 0..1):
/// tree crowns and hedges.
void AddBlob(TriangleMesh* mesh, const Eigen::Vector3f& centre, const Eigen::Vector3f& radii,
             float roughness, uint64_t seed, uint16_t mat);

enum class VehicleKind { kCar, kVan };

/// A car or van standing on z = ground_z at (x, y), heading `yaw_rad`. Every face is a vehicle
/// material: body paint, window glass, tyres.
void AddVehicle(TriangleMesh* mesh, VehicleKind kind, float x, float y, float ground_z,
                float yaw_rad, uint16_t paint_mat, uint16_t glass_mat, uint16_t tyre_mat);

}  // namespace ul::synth

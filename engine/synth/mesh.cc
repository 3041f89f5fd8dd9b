// engine/synth/mesh.cc
// Shape builders: everything the city is made of ends up as triangles tagged with a material.
#include "engine/synth/mesh.h"

#include <array>
#include <cmath>
#include <map>
#include <utility>

#include "engine/synth/random.h"

namespace ul::synth {

uint32_t TriangleMesh::AddVertex(const Eigen::Vector3f& p) {
  const auto index = static_cast<uint32_t>(num_vertices());
  xyz.push_back(p.x());
  xyz.push_back(p.y());
  xyz.push_back(p.z());
  return index;
}

void TriangleMesh::AddTriangle(uint32_t a, uint32_t b, uint32_t c, uint16_t mat) {
  triangles.push_back(a);
  triangles.push_back(b);
  triangles.push_back(c);
  material.push_back(mat);
}

void TriangleMesh::AddQuad(const Eigen::Vector3f& p0, const Eigen::Vector3f& p1,
                           const Eigen::Vector3f& p2, const Eigen::Vector3f& p3, uint16_t mat) {
  const uint32_t a = AddVertex(p0), b = AddVertex(p1), c = AddVertex(p2), d = AddVertex(p3);
  AddTriangle(a, b, c, mat);
  AddTriangle(a, c, d, mat);
}

void TriangleMesh::AddRect(float x0, float y0, float x1, float y1, float z, uint16_t mat) {
  if (!(x1 > x0) || !(y1 > y0)) return;
  AddQuad({x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}, mat);
}

void AddTaperedBox(TriangleMesh* mesh, const Eigen::Vector3f& c, float hx, float hy, float h,
                   float yaw_rad, float top_scale_x, float top_scale_y, float top_shift_x,
                   uint16_t side_mat, uint16_t top_mat) {
  const float cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  auto place = [&](float lx, float ly, float lz) {
    return Eigen::Vector3f(c.x() + cy * lx - sy * ly, c.y() + sy * lx + cy * ly, c.z() + lz);
  };
  const std::array<std::pair<float, float>, 4> corners = {{{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}};
  std::array<Eigen::Vector3f, 4> bottom, top;
  for (int i = 0; i < 4; ++i) {
    bottom[i] = place(corners[i].first * hx, corners[i].second * hy, 0.0f);
    top[i] = place(corners[i].first * hx * top_scale_x + top_shift_x,
                   corners[i].second * hy * top_scale_y, h);
  }
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4;
    mesh->AddQuad(bottom[i], bottom[j], top[j], top[i], side_mat);
  }
  mesh->AddQuad(top[0], top[1], top[2], top[3], top_mat);
}

void AddBox(TriangleMesh* mesh, float x0, float y0, float z0, float x1, float y1, float z1,
            uint16_t side_mat, uint16_t top_mat) {
  AddTaperedBox(mesh, {0.5f * (x0 + x1), 0.5f * (y0 + y1), z0}, 0.5f * (x1 - x0),
                0.5f * (y1 - y0), z1 - z0, 0.0f, 1.0f, 1.0f, 0.0f, side_mat, top_mat);
}

namespace {

// Unit icosphere subdivided once (42 vertices, 80 faces), built once.
struct Icosphere {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<uint32_t, 3>> faces;
};

const Icosphere& UnitIcosphere() {
  static const Icosphere sphere = [] {
    Icosphere s;
    const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
    const float base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                               {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                               {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    for (const auto& v : base) s.vertices.push_back(Eigen::Vector3f(v[0], v[1], v[2]).normalized());
    const uint32_t f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                               {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                               {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                               {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoint;
    auto mid = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      s.vertices.push_back((s.vertices[a] + s.vertices[b]).normalized());
      const auto index = static_cast<uint32_t>(s.vertices.size() - 1);
      midpoint.emplace(key, index);
      return index;
    };
    for (const auto& tri : f) {
      const uint32_t ab = mid(tri[0], tri[1]), bc = mid(tri[1], tri[2]), ca = mid(tri[2], tri[0]);
      s.faces.push_back({tri[0], ab, ca});
      s.faces.push_back({tri[1], bc, ab});
      s.faces.push_back({tri[2], ca, bc});
      s.faces.push_back({ab, bc, ca});
    }
    return s;
  }();
  return sphere;
}

}  // namespace

void AddBlob(TriangleMesh* mesh, const Eigen::Vector3f& centre, const Eigen::Vector3f& radii,
             float roughness, uint64_t seed, uint16_t mat) {
  const Icosphere& sphere = UnitIcosphere();
  const auto first = static_cast<uint32_t>(mesh->num_vertices());
  for (size_t i = 0; i < sphere.vertices.size(); ++i) {
    const float jitter = 1.0f + roughness * (ToUnit(HashCombine(seed, i)) - 0.5f) * 2.0f;
    mesh->AddVertex(centre + (sphere.vertices[i].cwiseProduct(radii) * jitter));
  }
  for (const auto& f : sphere.faces) mesh->AddTriangle(first + f[0], first + f[1], first + f[2], mat);
}

void AddVehicle(TriangleMesh* mesh, VehicleKind kind, float x, float y, float ground_z,
                float yaw_rad, uint16_t paint_mat, uint16_t glass_mat, uint16_t tyre_mat) {
  const float cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  auto at = [&](float lx, float ly, float lz) {
    return Eigen::Vector3f(x + cy * lx - sy * ly, y + sy * lx + cy * ly, ground_z + lz);
  };
  const bool van = kind == VehicleKind::kVan;
  const float hx = van ? 2.5f : 2.15f, hy = van ? 1.0f : 0.9f;
  const float clearance = 0.3f;
  // Wheels: four dark boxes under the body, slightly inset.
  for (int sx : {-1, 1}) {
    for (int syy : {-1, 1}) {
      const Eigen::Vector3f c = at(sx * (hx - 0.75f), syy * (hy - 0.12f), 0.0f);
      AddTaperedBox(mesh, c, 0.33f, 0.11f, clearance + 0.05f, yaw_rad, 1.0f, 1.0f, 0.0f, tyre_mat,
                    tyre_mat);
    }
  }
  if (van) {
    // Tall body with a sloped front and a windscreen band.
    AddTaperedBox(mesh, at(0, 0, clearance), hx, hy, 0.9f, yaw_rad, 1.0f, 1.0f, 0.0f, paint_mat,
                  paint_mat);
    AddTaperedBox(mesh, at(-0.15f, 0, clearance + 0.9f), hx - 0.15f, hy, 0.45f, yaw_rad, 0.96f,
                  0.98f, -0.1f, glass_mat, paint_mat);
    AddTaperedBox(mesh, at(-0.35f, 0, clearance + 1.35f), hx - 0.35f, hy * 0.98f, 0.55f, yaw_rad,
                  0.97f, 0.97f, 0.0f, paint_mat, paint_mat);
  } else {
    // Body, then a tapered glass cabin, then a painted roof slab.
    AddTaperedBox(mesh, at(0, 0, clearance), hx, hy, 0.55f, yaw_rad, 0.98f, 1.0f, 0.0f, paint_mat,
                  paint_mat);
    AddTaperedBox(mesh, at(-0.25f, 0, clearance + 0.55f), 1.25f, hy * 0.92f, 0.42f, yaw_rad, 0.7f,
                  0.85f, -0.1f, glass_mat, glass_mat);
    AddTaperedBox(mesh, at(-0.35f, 0, clearance + 0.97f), 0.85f, hy * 0.78f, 0.05f, yaw_rad, 1.0f,
                  1.0f, 0.0f, paint_mat, paint_mat);
  }
}

}  // namespace ul::synth

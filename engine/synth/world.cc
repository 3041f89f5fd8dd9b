// engine/synth/world.cc
// City generator: street grid, block rings (kerb, verge, pavement, setback), then buildings,
// parks, trees, hedges, parked cars and moving traffic. Coplanar overlaps are avoided on purpose
// (stacked layers differ in height) so every ray has one unambiguous closest primitive.
#include "engine/synth/world.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "engine/synth/random.h"

namespace ul::synth {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
constexpr int kBlocksPerAxis = 6;

struct Palette {
  uint16_t tarmac, marking, pavement, kerb, bark, field;
  std::array<uint16_t, 3> grass, leaves;
  std::array<uint16_t, 2> dirt;
};

class CityBuilder {
 public:
  explicit CityBuilder(uint64_t seed) : rng_(seed) { world_.seed = seed; }

  World Build() {
    MakeStreets();
    MakePalette();
    MakeGround();
    for (size_t i = 0; i + 1 < world_.streets.x_m.size(); ++i) {
      for (size_t j = 0; j + 1 < world_.streets.y_m.size(); ++j) {
        const float r = world_.streets.road_half_width_m;
        MakeBlock(world_.streets.x_m[i] + r, world_.streets.y_m[j] + r,
                  world_.streets.x_m[i + 1] - r, world_.streets.y_m[j + 1] - r);
      }
    }
    MakeParkedCarsAndMarkings();
    MakeTraffic();
    return std::move(world_);
  }

 private:
  uint16_t AddMaterial(uint8_t label, Pattern pattern, const Eigen::Vector3f& albedo,
                       float reflectance, float dropout = 0.0f, float window_spacing_m = 0.0f) {
    Material m;
    m.label = label;
    m.pattern = pattern;
    m.albedo = albedo.cwiseMax(0.0f).cwiseMin(1.0f);
    m.reflectance = reflectance;
    m.dropout = dropout;
    m.window_spacing_m = window_spacing_m;
    m.seed = static_cast<uint32_t>(rng_.Next());
    world_.materials.push_back(m);
    return static_cast<uint16_t>(world_.materials.size() - 1);
  }

  // Colour variation: a brightness factor and a small per-channel tint.
  Eigen::Vector3f Vary(const Eigen::Vector3f& base, float brightness, float tint) {
    const float k = rng_.Uniform(1.0f - brightness, 1.0f + brightness);
    return Eigen::Vector3f(base.x() * k * rng_.Uniform(1 - tint, 1 + tint),
                           base.y() * k * rng_.Uniform(1 - tint, 1 + tint),
                           base.z() * k * rng_.Uniform(1 - tint, 1 + tint));
  }

  void MakeStreets() {
    StreetGrid& g = world_.streets;
    g.road_half_width_m = rng_.Uniform(5.3f, 6.3f);
    g.lane_offset_m = 1.7f;
    g.kerb_height_m = rng_.Uniform(0.1f, 0.15f);
    float x = 0.0f, y = 0.0f;
    g.x_m.push_back(x);
    g.y_m.push_back(y);
    for (int i = 0; i < kBlocksPerAxis; ++i) {
      x += rng_.Uniform(55.0f, 95.0f);
      y += rng_.Uniform(55.0f, 95.0f);
      g.x_m.push_back(x);
      g.y_m.push_back(y);
    }
  }

  void MakePalette() {
    p_.tarmac = AddMaterial(kTarmac, Pattern::kTarmac, Vary({0.085f, 0.085f, 0.09f}, 0.2f, 0.03f), 0.22f);
    p_.marking = AddMaterial(kTarmac, Pattern::kMarking, {0.72f, 0.72f, 0.68f}, 0.65f);
    p_.pavement = AddMaterial(kTarmac, Pattern::kPavement, Vary({0.3f, 0.29f, 0.27f}, 0.2f, 0.04f), 0.3f);
    p_.kerb = AddMaterial(kTarmac, Pattern::kKerb, Vary({0.4f, 0.4f, 0.38f}, 0.1f, 0.02f), 0.35f);
    p_.bark = AddMaterial(kFoliage, Pattern::kBark, Vary({0.14f, 0.095f, 0.06f}, 0.2f, 0.05f), 0.3f);
    p_.field = AddMaterial(kGrass, Pattern::kGrass, Vary({0.11f, 0.19f, 0.05f}, 0.15f, 0.05f), 0.45f);
    for (auto& g : p_.grass) g = AddMaterial(kGrass, Pattern::kGrass, Vary({0.1f, 0.2f, 0.04f}, 0.25f, 0.12f), 0.45f);
    for (auto& l : p_.leaves) l = AddMaterial(kFoliage, Pattern::kLeaves, Vary({0.055f, 0.14f, 0.035f}, 0.3f, 0.15f), 0.5f);
    for (auto& d : p_.dirt) d = AddMaterial(kDirt, Pattern::kDirt, Vary({0.32f, 0.22f, 0.12f}, 0.2f, 0.08f), 0.3f);
    world_.car_glass_material = AddMaterial(kVehicle, Pattern::kCarGlass, {0.03f, 0.035f, 0.042f}, 0.1f, 0.3f);
    world_.tyre_material = AddMaterial(kVehicle, Pattern::kTyre, {0.025f, 0.025f, 0.025f}, 0.05f);
  }

  uint16_t Grass() { return p_.grass[rng_.UniformInt(0, 2)]; }
  uint16_t Leaves() { return p_.leaves[rng_.UniformInt(0, 2)]; }

  uint16_t WallMaterial() {
    const float r = rng_.Uniform(0.0f, 1.0f);
    const float spacing = rng_.Bernoulli(0.8f) ? rng_.Uniform(2.4f, 3.6f) : 0.0f;
    if (r < 0.33f) {
      static const Eigen::Vector3f kBricks[3] = {{0.36f, 0.12f, 0.065f}, {0.28f, 0.14f, 0.08f}, {0.5f, 0.38f, 0.22f}};
      return AddMaterial(kTexturedWall, Pattern::kBrick, Vary(kBricks[rng_.UniformInt(0, 2)], 0.15f, 0.06f), 0.35f, 0.0f, spacing);
    }
    if (r < 0.5f) {
      static const Eigen::Vector3f kStones[2] = {{0.45f, 0.4f, 0.31f}, {0.36f, 0.36f, 0.34f}};
      return AddMaterial(kTexturedWall, Pattern::kStone, Vary(kStones[rng_.UniformInt(0, 1)], 0.15f, 0.05f), 0.35f, 0.0f, spacing);
    }
    if (r < 0.76f) {
      static const Eigen::Vector3f kPlasters[5] = {{0.7f, 0.62f, 0.47f}, {0.74f, 0.73f, 0.69f}, {0.68f, 0.5f, 0.44f},
                                                   {0.7f, 0.6f, 0.32f},  {0.5f, 0.57f, 0.63f}};
      return AddMaterial(kSmoothWall, Pattern::kPlaster, Vary(kPlasters[rng_.UniformInt(0, 4)], 0.1f, 0.03f), 0.5f, 0.0f, spacing);
    }
    if (r < 0.9f) {
      return AddMaterial(kSmoothWall, Pattern::kConcrete, Vary({0.42f, 0.41f, 0.39f}, 0.15f, 0.03f), 0.4f, 0.0f, spacing);
    }
    return AddMaterial(kSmoothWall, Pattern::kGlass, Vary({0.12f, 0.16f, 0.2f}, 0.2f, 0.1f), 0.12f, 0.35f);
  }

  uint16_t PaintMaterial() {
    static const Eigen::Vector3f kPaints[8] = {{0.75f, 0.75f, 0.75f}, {0.03f, 0.03f, 0.035f}, {0.4f, 0.41f, 0.43f},
                                               {0.5f, 0.04f, 0.03f},  {0.05f, 0.12f, 0.4f},   {0.06f, 0.2f, 0.1f},
                                               {0.2f, 0.2f, 0.22f},   {0.65f, 0.5f, 0.08f}};
    const Eigen::Vector3f c = Vary(kPaints[rng_.UniformInt(0, 7)], 0.1f, 0.08f);
    return AddMaterial(kVehicle, Pattern::kPaint, c, 0.25f + 0.5f * c.maxCoeff());
  }

  // Horizontal ring of width w inside [x0,x1]x[y0,y1] at height z; mats: south, north, west, east.
  void AddRing(float x0, float y0, float x1, float y1, float w, float z, const std::array<uint16_t, 4>& mats) {
    TriangleMesh& m = world_.mesh;
    m.AddRect(x0, y0, x1, y0 + w, z, mats[0]);
    m.AddRect(x0, y1 - w, x1, y1, z, mats[1]);
    m.AddRect(x0, y0 + w, x0 + w, y1 - w, z, mats[2]);
    m.AddRect(x1 - w, y0 + w, x1, y1 - w, z, mats[3]);
  }

  void AddTree(float x, float y, float z, float scale) {
    TriangleMesh& m = world_.mesh;
    const float trunk_h = rng_.Uniform(1.8f, 3.2f) * scale;
    const float r = rng_.Uniform(1.6f, 3.0f) * scale;
    AddTaperedBox(&m, {x, y, z}, 0.16f * scale, 0.16f * scale, trunk_h + 0.5f * r, rng_.Uniform(0, kPi), 0.6f, 0.6f,
                  0.0f, p_.bark, p_.bark);
    const uint16_t leaves = Leaves();
    const Eigen::Vector3f crown(x, y, z + trunk_h + 0.85f * r);
    AddBlob(&m, crown, {r, r * rng_.Uniform(0.8f, 1.1f), r * rng_.Uniform(0.75f, 1.15f)}, 0.35f, rng_.Next(), leaves);
    const float a = rng_.Uniform(0, 2 * kPi);
    AddBlob(&m, crown + Eigen::Vector3f(0.5f * r * std::cos(a), 0.5f * r * std::sin(a), 0.35f * r),
            Eigen::Vector3f::Constant(0.65f * r), 0.4f, rng_.Next(), leaves);
  }

  // Hedge along a line from (x0,y0) to (x1,y1) (axis-aligned), standing on z.
  void AddHedge(float x0, float y0, float x1, float y1, float z) {
    const uint16_t leaves = Leaves();
    const float len = std::hypot(x1 - x0, y1 - y0);
    const int n = std::max(1, static_cast<int>(len / 1.8f));
    const bool along_x = std::abs(x1 - x0) > std::abs(y1 - y0);
    const float h = rng_.Uniform(0.9f, 1.6f);
    for (int k = 0; k < n; ++k) {
      const float t = (k + 0.5f) / n;
      const Eigen::Vector3f c(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, z + 0.5f * h);
      const Eigen::Vector3f radii = along_x ? Eigen::Vector3f(1.25f, 0.5f, 0.55f * h) : Eigen::Vector3f(0.5f, 1.25f, 0.55f * h);
      AddBlob(&world_.mesh, c, radii, 0.25f, rng_.Next(), leaves);
    }
  }

  void MakeGround() {
    const StreetGrid& g = world_.streets;
    TriangleMesh& m = world_.mesh;
    const float r = g.road_half_width_m;
    // Open field beyond the city, a little below street level.
    m.AddRect(g.x_m.front() - 200, g.y_m.front() - 200, g.x_m.back() + 200, g.y_m.back() + 200, -0.03f, p_.field);
    // Intersections and road segments, tiling the street network without overlaps.
    for (float x : g.x_m) {
      for (float y : g.y_m) m.AddRect(x - r, y - r, x + r, y + r, 0.0f, p_.tarmac);
    }
    for (size_t i = 0; i + 1 < g.x_m.size(); ++i) {
      for (float y : g.y_m) m.AddRect(g.x_m[i] + r, y - r, g.x_m[i + 1] - r, y + r, 0.0f, p_.tarmac);
    }
    for (size_t j = 0; j + 1 < g.y_m.size(); ++j) {
      for (float x : g.x_m) m.AddRect(x - r, g.y_m[j] + r, x + r, g.y_m[j + 1] - r, 0.0f, p_.tarmac);
    }
  }

  void MakeBlock(float x0, float y0, float x1, float y1) {
    TriangleMesh& m = world_.mesh;
    const float hk = world_.streets.kerb_height_m;
    // Kerb faces, facing the road.
    m.AddQuad({x0, y0, 0}, {x1, y0, 0}, {x1, y0, hk}, {x0, y0, hk}, p_.kerb);
    m.AddQuad({x1, y1, 0}, {x0, y1, 0}, {x0, y1, hk}, {x1, y1, hk}, p_.kerb);
    m.AddQuad({x0, y1, 0}, {x0, y0, 0}, {x0, y0, hk}, {x0, y1, hk}, p_.kerb);
    m.AddQuad({x1, y0, 0}, {x1, y1, 0}, {x1, y1, hk}, {x1, y0, hk}, p_.kerb);
    // Band 1: grass verge or pavement per side; band 2: pavement; band 3: setback.
    const float verge = rng_.Uniform(1.2f, 2.0f);
    std::array<uint16_t, 4> verge_mats;
    std::array<bool, 4> green_verge;
    for (int s = 0; s < 4; ++s) {
      // Grass verge, worn dirt verge, or paved to the kerb.
      const float r = rng_.Uniform(0.0f, 1.0f);
      green_verge[s] = r < 0.62f;
      verge_mats[s] = r < 0.5f ? Grass() : (r < 0.62f ? p_.dirt[rng_.UniformInt(0, 1)] : p_.pavement);
    }
    AddRing(x0, y0, x1, y1, verge, hk, verge_mats);
    const float pave = rng_.Uniform(1.5f, 2.8f);
    AddRing(x0 + verge, y0 + verge, x1 - verge, y1 - verge, pave, hk, {p_.pavement, p_.pavement, p_.pavement, p_.pavement});
    const float o1 = verge + pave;
    const float setback = rng_.Uniform(1.5f, 5.0f);
    std::array<uint16_t, 4> setback_mats;
    std::array<bool, 4> setback_grass;
    for (int s = 0; s < 4; ++s) {
      const float r = rng_.Uniform(0.0f, 1.0f);
      setback_grass[s] = r < 0.45f;
      setback_mats[s] = r < 0.45f ? Grass() : (r < 0.68f ? p_.pavement : p_.dirt[rng_.UniformInt(0, 1)]);
    }
    AddRing(x0 + o1, y0 + o1, x1 - o1, y1 - o1, setback, hk, setback_mats);
    const float cx0 = x0 + o1 + setback, cy0 = y0 + o1 + setback, cx1 = x1 - o1 - setback, cy1 = y1 - o1 - setback;

    // Street trees on green verges.
    for (int s = 0; s < 4; ++s) {
      if (!green_verge[s] || !rng_.Bernoulli(0.7f)) continue;
      const bool along_x = s < 2;
      const float lo = (along_x ? x0 : y0) + 4.0f, hi = (along_x ? x1 : y1) - 4.0f;
      const float fixed = (s == 0 ? y0 : s == 1 ? y1 : s == 2 ? x0 : x1) + (s % 2 == 0 ? 0.5f : -0.5f) * verge;
      for (float t = lo + rng_.Uniform(0, 6); t < hi; t += rng_.Uniform(7.0f, 13.0f)) {
        AddTree(along_x ? t : fixed, along_x ? fixed : t, hk, 0.8f);
      }
    }
    // Hedges along grass setbacks.
    for (int s = 0; s < 4; ++s) {
      if (!setback_grass[s] || !rng_.Bernoulli(0.35f)) continue;
      const float e = 0.6f;  // inset from the pavement edge
      const float ax0 = x0 + o1 + e, ay0 = y0 + o1 + e, ax1 = x1 - o1 - e, ay1 = y1 - o1 - e;
      if (s == 0) AddHedge(ax0, ay0, ax1, ay0, hk);
      if (s == 1) AddHedge(ax0, ay1, ax1, ay1, hk);
      if (s == 2) AddHedge(ax0, ay0 + 1.5f, ax0, ay1 - 1.5f, hk);
      if (s == 3) AddHedge(ax1, ay0 + 1.5f, ax1, ay1 - 1.5f, hk);
    }

    m.AddRect(cx0, cy0, cx1, cy1, hk, Grass());
    if (rng_.Bernoulli(0.25f)) {
      MakePark(cx0, cy0, cx1, cy1, hk);
    } else {
      MakeBuildings(cx0, cy0, cx1, cy1, hk);
    }
  }

  void MakePark(float cx0, float cy0, float cx1, float cy1, float hk) {
    TriangleMesh& m = world_.mesh;
    const uint16_t dirt = p_.dirt[rng_.UniformInt(0, 1)];
    // Paths at distinct heights so the crossing has no coplanar overlap.
    const float py = rng_.Uniform(cy0 + 8, std::max(cy0 + 8.5f, cy1 - 8)), w = rng_.Uniform(1.5f, 2.6f);
    m.AddRect(cx0, py - w, cx1, py + w, hk + 0.02f, dirt);
    const bool second = rng_.Bernoulli(0.6f);
    const float px = rng_.Uniform(cx0 + 8, std::max(cx0 + 8.5f, cx1 - 8));
    if (second) m.AddRect(px - w, cy0, px + w, cy1, hk + 0.03f, dirt);
    const int trees = rng_.UniformInt(10, 26);
    for (int k = 0; k < trees; ++k) {
      const float x = rng_.Uniform(cx0 + 2, cx1 - 2), y = rng_.Uniform(cy0 + 2, cy1 - 2);
      if (std::abs(y - py) < w + 2.5f || (second && std::abs(x - px) < w + 2.5f)) continue;
      AddTree(x, y, hk, rng_.Uniform(0.9f, 1.4f));
    }
    if (rng_.Bernoulli(0.5f)) AddHedge(cx0 + 1, cy0 + 1, cx0 + 1, cy1 - 1, hk);
  }

  void MakeBuildings(float cx0, float cy0, float cx1, float cy1, float hk) {
    TriangleMesh& m = world_.mesh;
    std::array<float, 4> depth;
    std::array<bool, 4> built;
    for (int s = 0; s < 4; ++s) {
      built[s] = rng_.Bernoulli(0.85f);
      depth[s] = built[s] ? rng_.Uniform(9.0f, 15.0f) : 0.0f;
    }
    for (int s = 0; s < 4; ++s) {
      const bool along_x = s < 2;
      // Sides 0/1 span the full width; 2/3 stop short of the rows of 0/1 (no overlapping boxes).
      const float lo = along_x ? cx0 : cy0 + std::max(depth[0], 0.0f);
      const float hi = along_x ? cx1 : cy1 - std::max(depth[1], 0.0f);
      if (!built[s]) {
        // Green frontage: trees behind a hedge.
        for (float t = lo + 3; t < hi - 3; t += rng_.Uniform(6.0f, 12.0f)) {
          const float inset = rng_.Uniform(3.0f, 6.0f);
          const float f = s == 0 ? cy0 + inset : s == 1 ? cy1 - inset : s == 2 ? cx0 + inset : cx1 - inset;
          AddTree(along_x ? t : f, along_x ? f : t, hk, rng_.Uniform(0.9f, 1.3f));
        }
        continue;
      }
      float t = lo;
      while (t < hi - 1.0f) {
        float w = rng_.Uniform(7.0f, 22.0f);
        if (hi - (t + w) < 7.0f) w = hi - t;
        if (rng_.Bernoulli(0.15f) && w < hi - t) {
          // A gap between buildings with a tree in it.
          const float mid = t + 0.5f * w;
          const float f = s == 0 ? cy0 + 3 : s == 1 ? cy1 - 3 : s == 2 ? cx0 + 3 : cx1 - 3;
          AddTree(along_x ? mid : f, along_x ? f : mid, hk, 1.0f);
          t += w;
          continue;
        }
        const float h = rng_.Uniform(5.0f, 24.0f);
        const uint16_t wall = WallMaterial();
        const float d = depth[s] * rng_.Uniform(0.8f, 1.0f);
        float bx0, by0, bx1, by1;
        if (s == 0) { bx0 = t; bx1 = t + w; by0 = cy0; by1 = cy0 + d; }
        else if (s == 1) { bx0 = t; bx1 = t + w; by0 = cy1 - d; by1 = cy1; }
        else if (s == 2) { by0 = t; by1 = t + w; bx0 = cx0; bx1 = cx0 + d; }
        else { by0 = t; by1 = t + w; bx0 = cx1 - d; bx1 = cx1; }
        AddBox(&m, bx0, by0, hk, bx1, by1, hk + h, wall, wall);
        t += w;
      }
    }
  }

  void MakeParkedCarsAndMarkings() {
    const StreetGrid& g = world_.streets;
    const float r = g.road_half_width_m;
    TriangleMesh& m = world_.mesh;
    for (int axis = 0; axis < 2; ++axis) {
      const auto& along = axis == 0 ? g.x_m : g.y_m;
      const auto& lines = axis == 0 ? g.y_m : g.x_m;
      for (float c : lines) {
        for (size_t i = 0; i + 1 < along.size(); ++i) {
          const float lo = along[i] + r, hi = along[i + 1] - r;
          // Dashed centre line.
          for (float t = lo + 2.0f; t + 3.0f < hi - 2.0f; t += 9.0f) {
            if (axis == 0) m.AddRect(t, c - 0.07f, t + 3.0f, c + 0.07f, 0.004f, p_.marking);
            else m.AddRect(c - 0.07f, t, c + 0.07f, t + 3.0f, 0.004f, p_.marking);
          }
          for (int side : {-1, 1}) {
            const float occupancy = rng_.Uniform(0.12f, 0.5f);
            for (float t = lo + 6.0f + rng_.Uniform(0, 3); t < hi - 8.0f;) {
              const bool van = rng_.Bernoulli(0.2f);
              const float half = van ? 2.5f : 2.15f;
              if (rng_.Bernoulli(occupancy)) {
                const float s = t + half, lateral = c + side * (r - 1.15f);
                // Right-hand traffic: the side at -y (axis 0) or +x (axis 1) faces +along.
                const bool forward = axis == 0 ? side < 0 : side > 0;
                const float yaw = (axis == 0 ? 0.0f : 0.5f * kPi) + (forward ? 0.0f : kPi) + rng_.Uniform(-0.03f, 0.03f);
                AddVehicle(&m, van ? VehicleKind::kVan : VehicleKind::kCar, axis == 0 ? s : lateral,
                           axis == 0 ? lateral : s, 0.0f, yaw, PaintMaterial(), world_.car_glass_material,
                           world_.tyre_material);
              }
              t += 2 * half + rng_.Uniform(0.8f, 5.0f);
            }
          }
        }
      }
    }
  }

  void MakeTraffic() {
    const StreetGrid& g = world_.streets;
    for (int axis = 0; axis < 2; ++axis) {
      const auto& along = axis == 0 ? g.x_m : g.y_m;
      const int lines = static_cast<int>((axis == 0 ? g.y_m : g.x_m).size());
      for (int line = 1; line + 1 < lines; ++line) {
        const int cars = rng_.UniformInt(1, 4);
        for (int k = 0; k < cars; ++k) {
          TrafficCar car;
          car.axis = axis;
          car.line = line;
          car.direction = rng_.Bernoulli(0.5f) ? 1 : -1;
          car.start_m = rng_.Uniform(along.front(), along.back());
          car.speed_mps = rng_.Uniform(7.0f, 12.0f);
          car.kind = rng_.Bernoulli(0.2f) ? VehicleKind::kVan : VehicleKind::kCar;
          car.paint_material = PaintMaterial();
          world_.traffic.push_back(car);
        }
      }
    }
  }

  Rng rng_;
  World world_;
  Palette p_{};
};

}  // namespace

World GenerateWorld(uint64_t seed) { return CityBuilder(seed).Build(); }

void TrafficPose(const World& world, const TrafficCar& car, double time_s, float* x, float* y, float* yaw_rad) {
  const StreetGrid& g = world.streets;
  const auto& along = car.axis == 0 ? g.x_m : g.y_m;
  const double lo = along.front(), len = along.back() - along.front();
  double s = car.start_m + car.direction * car.speed_mps * time_s - lo;
  s = lo + (s - len * std::floor(s / len));
  const float lane = g.lane_offset_m;
  if (car.axis == 0) {
    *x = static_cast<float>(s);
    *y = g.y_m[car.line] - car.direction * lane;
    *yaw_rad = car.direction > 0 ? 0.0f : kPi;
  } else {
    *x = g.x_m[car.line] + car.direction * lane;
    *y = static_cast<float>(s);
    *yaw_rad = car.direction > 0 ? 0.5f * kPi : -0.5f * kPi;
  }
}

TriangleMesh TrafficMesh(const World& world, double time_s, const Eigen::Vector2f& ego_xy, float clear_radius_m) {
  TriangleMesh mesh;
  for (const TrafficCar& car : world.traffic) {
    float x, y, yaw;
    TrafficPose(world, car, time_s, &x, &y, &yaw);
    if ((Eigen::Vector2f(x, y) - ego_xy).norm() < clear_radius_m) continue;
    AddVehicle(&mesh, car.kind, x, y, 0.0f, yaw, car.paint_material, world.car_glass_material, world.tyre_material);
  }
  return mesh;
}

}  // namespace ul::synth

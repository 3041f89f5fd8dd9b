// engine/synth/materials.cc
// Procedural textures: brick and stone show a visible block pattern, plaster/concrete/glass stay
// low-texture, foliage is leafy multi-scale noise: the contrast the paper's hue/saturation
// features (Table 2) are meant to pick up.
#include "engine/synth/materials.h"

#include <algorithm>
#include <cmath>

#include "engine/synth/random.h"

namespace ul::synth {
namespace {

float Frac(float x) { return x - std::floor(x); }

// Two octaves of value noise, mean ~0.5.
float Fbm(float x, float y, uint32_t seed) {
  return 0.65f * ValueNoise(x, y, seed) + 0.35f * ValueNoise(2.7f * x + 11.3f, 2.7f * y - 7.1f, seed + 1);
}

// Windows on a facade: dark glass panes with a sky-reflection gradient.
bool Window(float u, float v, float spacing_m, uint32_t seed, Eigen::Vector3f* colour) {
  if (spacing_m <= 0.0f || v < 0.9f) return false;
  const float fu = Frac(u / spacing_m), fv = Frac(v / 3.0f);
  if (fu < 0.22f || fu > 0.78f || fv < 0.3f || fv > 0.82f) return false;
  const int32_t cu = static_cast<int32_t>(std::floor(u / spacing_m));
  const int32_t cv = static_cast<int32_t>(std::floor(v / 3.0f));
  const float lit = Lattice(cu, cv, seed + 7);
  const float k = 0.05f + 0.08f * fv + 0.05f * lit;
  *colour = Eigen::Vector3f(k * 0.8f, k * 0.9f, k * 1.1f);
  return true;
}

}  // namespace

Eigen::Vector3f Albedo(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  // Surface coordinates: ground uses (x, y); walls use (along-wall, height).
  const bool horizontal = std::abs(n.z()) > 0.7f;
  const float u = horizontal ? p.x() : (std::abs(n.x()) > std::abs(n.y()) ? p.y() : p.x());
  const float v = horizontal ? p.y() : p.z();
  const uint32_t s = m.seed;
  const Eigen::Vector3f& a = m.albedo;
  Eigen::Vector3f win;
  switch (m.pattern) {
    case Pattern::kTarmac: {
      const float k = (0.8f + 0.35f * Fbm(u * 3.0f, v * 3.0f, s)) *
                      (0.88f + 0.24f * ValueNoise(u * 0.15f, v * 0.15f, s + 3)) +
                      0.25f * (Lattice(static_cast<int32_t>(std::floor(u * 40.0f)),
                                       static_cast<int32_t>(std::floor(v * 40.0f)), s + 5) - 0.5f);
      return a * k;
    }
    case Pattern::kMarking:
      return a * (0.85f + 0.15f * ValueNoise(u * 5.0f, v * 5.0f, s));
    case Pattern::kPavement: {
      const float fu = Frac(u / 0.6f), fv = Frac(v / 0.6f);
      if (fu < 0.04f || fv < 0.04f) return a * 0.6f;
      const float slab = Lattice(static_cast<int32_t>(std::floor(u / 0.6f)),
                                 static_cast<int32_t>(std::floor(v / 0.6f)), s);
      return a * ((0.88f + 0.24f * slab) * (0.93f + 0.14f * ValueNoise(u * 6.0f, v * 6.0f, s + 1)));
    }
    case Pattern::kKerb:
      return a * (0.85f + 0.3f * ValueNoise(u * 4.0f, v * 4.0f, s));
    case Pattern::kGrass: {
      const float blades = Fbm(u * 9.0f, v * 9.0f, s);
      const float patch = ValueNoise(u * 0.4f, v * 0.4f, s + 9);
      const Eigen::Vector3f dry(a.x() * 1.7f, a.y() * 1.15f, a.z() * 0.9f);
      return (a + (dry - a) * patch) * (0.6f + 0.8f * blades);
    }
    case Pattern::kDirt: {
      const float k = 0.72f + 0.5f * Fbm(u * 2.5f, v * 2.5f, s);
      const float pebble = Lattice(static_cast<int32_t>(std::floor(u * 30.0f)),
                                   static_cast<int32_t>(std::floor(v * 30.0f)), s + 2);
      return a * (k + (pebble > 0.9f ? 0.35f : 0.0f));
    }
    case Pattern::kPlaster:
      if (!horizontal && Window(u, v, m.window_spacing_m, s, &win)) return win;
      return a * (0.96f + 0.08f * ValueNoise(u * 0.5f, v * 0.5f, s));
    case Pattern::kConcrete: {
      if (!horizontal && Window(u, v, m.window_spacing_m, s, &win)) return win;
      const float joint = (Frac(v / 3.0f) < 0.012f || Frac(u / 4.0f) < 0.008f) ? 0.85f : 1.0f;
      return a * joint * (0.93f + 0.1f * ValueNoise(u * 1.5f, v * 1.5f, s));
    }
    case Pattern::kGlass: {
      const float fu = Frac(u / 1.6f), fv = Frac(v / 3.2f);
      if (fu < 0.05f || fv < 0.04f) return Eigen::Vector3f(0.18f, 0.19f, 0.2f);
      const float reflect = 0.85f + 0.3f * Frac(v / 3.2f);
      return a * reflect;
    }
    case Pattern::kBrick: {
      if (!horizontal && Window(u, v, m.window_spacing_m, s, &win)) return win;
      const float row_h = 0.075f, brick_w = 0.23f;
      const int32_t row = static_cast<int32_t>(std::floor(v / row_h));
      const float uu = u + ((row & 1) ? 0.5f * brick_w : 0.0f);
      const int32_t col = static_cast<int32_t>(std::floor(uu / brick_w));
      if (Frac(v / row_h) < 0.16f || Frac(uu / brick_w) < 0.05f) return Eigen::Vector3f(0.42f, 0.4f, 0.36f);
      const float k = 0.62f + 0.7f * Lattice(col, row, s);
      return a * k * (0.9f + 0.2f * ValueNoise(u * 12.0f, v * 12.0f, s + 1));
    }
    case Pattern::kStone: {
      if (!horizontal && Window(u, v, m.window_spacing_m, s, &win)) return win;
      const float row_h = 0.32f;
      const int32_t row = static_cast<int32_t>(std::floor(v / row_h));
      const float width = 0.38f + 0.35f * Lattice(row, 0, s + 4);
      const float uu = u + width * Lattice(row, 1, s + 4);
      const int32_t col = static_cast<int32_t>(std::floor(uu / width));
      if (Frac(v / row_h) < 0.07f || Frac(uu / width) < 0.04f) return a * 0.45f;
      const float k = 0.65f + 0.6f * Lattice(col, row, s);
      return a * k * (0.85f + 0.3f * ValueNoise(u * 8.0f, v * 8.0f, s + 2));
    }
    case Pattern::kLeaves: {
      // Leafy: mix of two greens at leaf scale, dark gaps between clumps.
      const float x = p.x() + 0.6f * p.z(), y = p.y() - 0.8f * p.z();
      const float leaf = Fbm(x * 7.0f, y * 7.0f, s);
      const float clump = ValueNoise(x * 1.3f + p.z() * 1.1f, y * 1.3f, s + 3);
      const Eigen::Vector3f light(a.x() * 1.5f, a.y() * 1.45f, a.z() * 0.8f);
      Eigen::Vector3f c = a + (light - a) * leaf;
      if (leaf < 0.3f) c *= 0.45f;
      return c * (0.6f + 0.8f * clump);
    }
    case Pattern::kBark:
      return a * (0.65f + 0.5f * ValueNoise(u * 3.0f, v * 14.0f, s));
    case Pattern::kPaint:
      return a * (0.96f + 0.06f * ValueNoise(u * 2.0f, v * 2.0f, s));
    case Pattern::kCarGlass:
    case Pattern::kTyre:
      return a;
  }
  return a;
}

}  // namespace ul::synth

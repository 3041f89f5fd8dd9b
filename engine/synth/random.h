// engine/synth/random.h
// Counter-based random numbers for the synthetic city (issue 3): every draw is a pure function of
// (seed, indices), so output is byte-identical whatever the thread count. No paper equation.
#pragma once

#include <cmath>
#include <cstdint>

namespace ul::synth {

/// SplitMix64 finaliser: a bijective 64-bit mix with good avalanche.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// Combines a seed with an index into a new, independent seed.
inline uint64_t HashCombine(uint64_t seed, uint64_t value) {
  return Mix64(seed ^ Mix64(value + 0x632be59bd9b4e019ULL));
}

/// Uniform in [0, 1) from the top 24 bits of a hash.
inline float ToUnit(uint64_t h) { return static_cast<float>(h >> 40) * (1.0f / 16777216.0f); }

/// 32-bit lattice hash for textures: uniform in [0, 1) from integer cell coordinates.
inline float Lattice(int32_t x, int32_t y, uint32_t seed) {
  uint32_t h = static_cast<uint32_t>(x) * 0x8da6b343u ^ static_cast<uint32_t>(y) * 0xd8163841u ^
               seed * 0xcb1ab31fu;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  h *= 0x27d4eb2du;
  h ^= h >> 16;
  return static_cast<float>(h & 0xffffffu) * (1.0f / 16777216.0f);
}

/// Smooth 2D value noise in [0, 1) with unit cell size.
inline float ValueNoise(float x, float y, uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int32_t ix = static_cast<int32_t>(fx), iy = static_cast<int32_t>(fy);
  float tx = x - fx, ty = y - fy;
  tx = tx * tx * (3.0f - 2.0f * tx);
  ty = ty * ty * (3.0f - 2.0f * ty);
  const float a = Lattice(ix, iy, seed), b = Lattice(ix + 1, iy, seed);
  const float c = Lattice(ix, iy + 1, seed), d = Lattice(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

/// Sequential generator for world building (single-threaded by construction, seeded per
/// sequence). SplitMix64 stream; all helpers are defined here so results never depend on the
/// standard library's distribution implementations.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(Mix64(seed)) {}
  uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return Mix64(state_);
  }
  /// Uniform in [lo, hi).
  float Uniform(float lo, float hi) { return lo + (hi - lo) * ToUnit(Next()); }
  /// Uniform integer in [lo, hi] (inclusive).
  int UniformInt(int lo, int hi) {
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool Bernoulli(float p) { return ToUnit(Next()) < p; }

 private:
  uint64_t state_;
};

/// Approximately standard normal from one hash (sum of four uniforms, variance-corrected):
/// cheap, deterministic, bounded at +-3.46.
inline float HashNormal(uint64_t h) {
  const float s = static_cast<float>(h & 0xffff) + static_cast<float>((h >> 16) & 0xffff) +
                  static_cast<float>((h >> 32) & 0xffff) + static_cast<float>((h >> 48) & 0xffff);
  return (s * (1.0f / 65536.0f) - 2.0f) * 1.7320508f;
}

}  // namespace ul::synth

// tests/engine/mrf/scan_polar_test.cc
// ScanPolar against the plain scalar expressions (std::atan2, glibc's atan2f; std::sqrt and
// the division) bit for bit, on every SIMD target this machine runs: random bit patterns
// (zeros, subnormals, infinities and NaNs among them), lidar-like points, and ratios |y / x|
// at each of atanf's reduction thresholds and atan2f's special cases, with scan lengths that
// leave a tail.
#include "engine/mrf/scan_polar.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "simd/targets.h"

namespace ul::mrf {
namespace {

class TargetGuard {
 public:
  ~TargetGuard() { simd::ForceTarget("best"); }
};

std::vector<io::LidarPoint> Points(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uni(-1.0f, 1.0f);
  std::vector<io::LidarPoint> pts(n);
  // Where atanf changes its reduction (7/16, 11/16, 19/16, 39/16), and its tiny / huge cut-offs.
  const float thresholds[] = {0.4375f, 0.6875f, 1.1875f, 2.4375f, 0x1p-29f, 0x1p25f, 1.0f};
  for (auto& p : pts) {
    switch (rng() % 5) {
      case 0:  // any bit pattern
        p.x = std::bit_cast<float>(uint32_t(rng()));
        p.y = std::bit_cast<float>(uint32_t(rng()));
        break;
      case 1:  // a lidar point
        p.x = 80.0f * uni(rng);
        p.y = 80.0f * uni(rng);
        break;
      case 2: {  // ranges over ten decades
        const float a = 3.2f * uni(rng), r = std::exp(11.0f * uni(rng));
        p.x = r * std::cos(a);
        p.y = r * std::sin(a);
        break;
      }
      case 3: {  // |y / x| within 3 ulps of a threshold, in every quadrant
        const float t = std::bit_cast<float>(std::bit_cast<uint32_t>(thresholds[rng() % 7]) +
                                             uint32_t(rng() % 7) - 3u);
        p.x = (rng() % 2 ? -1.0f : 1.0f) * (0.1f + 50.0f * std::abs(uni(rng)));
        p.y = (rng() % 2 ? -1.0f : 1.0f) * t * std::abs(p.x);
        break;
      }
      default: {  // atan2f's special cases
        const float specials[] = {0.0f, -0.0f, 1.0f, -1.0f, INFINITY, -INFINITY, NAN, 1e-40f};
        p.x = rng() % 2 ? specials[rng() % 8] : uni(rng);
        p.y = rng() % 2 ? specials[rng() % 8] : uni(rng);
      }
    }
  }
  return pts;
}

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }

TEST(MrfScanPolar, MatchesScalarExpressionsOnEveryTarget) {
  TargetGuard guard;
  std::vector<io::LidarPoint> pts = Points(400000, 21);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> uni(-3.0f, 3.0f);
  for (auto& p : pts) p.z = rng() % 50 == 0 ? std::bit_cast<float>(uint32_t(rng())) : uni(rng);
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    for (const size_t n : {size_t(0), size_t(1), size_t(15), size_t(17), pts.size() - 3}) {
      std::vector<float> az(n + 1, 7.0f), range(n + 1, 7.0f), slope(n + 1, 7.0f);
      ScanPolar(std::span(pts).first(n), az.data(), range.data(), slope.data());
      size_t wrong = 0;
      for (size_t k = 0; k < n; ++k) {
        const io::LidarPoint& p = pts[k];
        const float want_az = std::atan2(p.y, p.x);
        const float want_range = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
        const float rho = std::sqrt(p.x * p.x + p.y * p.y);
        const float want_slope = rho > 0.0f ? p.z / rho : std::numeric_limits<float>::quiet_NaN();
        // NaNs compared by their bits too.
        if (SameBits(want_az, az[k]) && SameBits(want_range, range[k]) &&
            SameBits(want_slope, slope[k])) {
          continue;
        }
        if (++wrong <= 5) {
          ADD_FAILURE() << target << ": point (" << std::hexfloat << p.x << ", " << p.y << ", "
                        << p.z << "): azimuth " << want_az << " / " << az[k] << ", range "
                        << want_range << " / " << range[k] << ", slope " << want_slope << " / "
                        << slope[k];
        }
      }
      EXPECT_EQ(wrong, 0u) << target << " n " << n;
      EXPECT_TRUE(az[n] == 7.0f && range[n] == 7.0f && slope[n] == 7.0f)
          << "wrote past the end, " << target;
    }
  }
}

}  // namespace
}  // namespace ul::mrf

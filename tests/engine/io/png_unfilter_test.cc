// Tests engine/io/png_unfilter: the dispatched row unfiltering (SSSE3 for Sub on RGB) equals the
// scalar reference byte for byte, on random rows of every width 1..70 (across the 5-pixel steps
// and the scalar tail) and KITTI's 1241, for every filter and sample count. Integer arithmetic:
// exact equality. Bytes past the row must stay untouched.
#include "engine/io/png_unfilter.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

namespace ul::io {
namespace {

TEST(PngUnfilterTest, DispatchedEqualsScalarReference) {
  std::mt19937 rng(5);
  std::vector<size_t> widths;
  for (size_t w = 1; w <= 70; ++w) widths.push_back(w);
  widths.push_back(1241);
  for (size_t width : widths) {
    for (int channels = 1; channels <= 4; ++channels) {
      std::vector<unsigned char> filtered(width * channels), above(3 * width);
      for (auto& b : filtered) b = static_cast<unsigned char>(rng());
      for (auto& b : above) b = static_cast<unsigned char>(rng());
      for (int filter = 0; filter <= 4; ++filter) {
        SCOPED_TRACE(::testing::Message() << "width " << width << " channels " << channels
                                          << " filter " << filter);
        constexpr size_t kGuard = 16;  // bytes past the row that must stay as they were
        std::vector<unsigned char> want(3 * width + kGuard, 0xa5), got(3 * width + kGuard, 0xa5);
        UnfilterRowToBgrRef(channels, filter, filtered.data(), above.data(), want.data(), width);
        UnfilterRowToBgr(channels, filter, filtered.data(), above.data(), got.data(), width);
        ASSERT_EQ(got, want);
      }
    }
  }
}

TEST(PngUnfilterTest, SubOnRgbIsARunningSumPerChannelInBgrOrder) {
  // Filtered bytes all 1 with a first pixel (10, 20, 30): pixel x is (10 + x, 20 + x, 30 + x).
  const size_t width = 23;
  std::vector<unsigned char> filtered(3 * width, 1), above(3 * width, 0), out(3 * width);
  filtered[0] = 10, filtered[1] = 20, filtered[2] = 30;
  UnfilterRowToBgr(3, 1, filtered.data(), above.data(), out.data(), width);
  for (size_t x = 0; x < width; ++x) {
    EXPECT_EQ(out[3 * x + 2], 10 + x) << x;  // R
    EXPECT_EQ(out[3 * x + 1], 20 + x) << x;  // G
    EXPECT_EQ(out[3 * x + 0], 30 + x) << x;  // B
  }
}

}  // namespace
}  // namespace ul::io

// kernels/gaussian_smooth.cc
// Highway kernel of the separable Gaussian smoothing that precedes FH's grid graph (front end
// step 1, Felzenszwalb & Huttenlocher 2004, section 4.1). Per output row: the vertical pass runs
// on the interleaved 8-bit row as one flat array (channels do not mix), converting to float on
// load; the result is split into three planar rows with the reflected borders written out, and
// the horizontal pass reads those with unaligned loads. Cost model (KITTI 1241x376, sigma 0.8:
// 7 taps): 2 x 7 multiplies and adds per value, 1.4 M values, one read of the image and one write
// of the planes; the row buffers stay in L1.
#include "kernels/gaussian_smooth.h"

#include <vector>

// No contraction of a * b + c into a fused multiply-add on FMA targets: the reference, compiled
// for baseline x86-64, rounds twice (see kernels/edge_weights.cc).
#pragma GCC optimize("fp-contract=off")

#ifndef UL_KERNELS_GAUSSIAN_SMOOTH_SCALAR_
#define UL_KERNELS_GAUSSIAN_SMOOTH_SCALAR_
namespace ul::kernels {

size_t Reflect101(ptrdiff_t i, size_t n) {
  if (n == 1) return 0;
  const ptrdiff_t m = static_cast<ptrdiff_t>(n);
  while (i < 0 || i >= m) i = i < 0 ? -i : 2 * m - 2 - i;
  return static_cast<size_t>(i);
}

namespace {

// The sums of the definition, one value each, in index order (shared by the reference and the
// vector loops' tails).
float VerticalSum(const uint8_t* const* rows, const float* taps, size_t count, size_t x) {
  float acc = taps[0] * static_cast<float>(rows[0][x]);
  for (size_t i = 1; i < count; ++i) acc = acc + taps[i] * static_cast<float>(rows[i][x]);
  return acc;
}

float HorizontalSum(const float* padded, const float* taps, size_t count, size_t x) {
  float acc = taps[0] * padded[x];
  for (size_t j = 1; j < count; ++j) acc = acc + taps[j] * padded[x + j];
  return acc;
}

// Source row pointers of output row y (reflected at the top and bottom).
void SourceRows(const uint8_t* src, size_t src_stride, size_t height, size_t radius, size_t y,
                const uint8_t** rows) {
  for (size_t i = 0; i < 2 * radius + 1; ++i) {
    rows[i] = src + Reflect101(static_cast<ptrdiff_t>(y + i) - static_cast<ptrdiff_t>(radius), height) * src_stride;
  }
}

// Splits an interleaved row of vertical sums into three planar rows of width + 2 * radius with
// the reflected border values written out (padded[c][radius + x] is column x), columns from
// `first` on (the vector loop does the ones before).
void SplitAndPad(const float* vrow, size_t width, size_t radius, size_t first, float* const padded[3]) {
  for (size_t x = first; x < width; ++x) {
    for (int c = 0; c < 3; ++c) padded[c][radius + x] = vrow[3 * x + c];
  }
  for (int c = 0; c < 3; ++c) {
    for (size_t j = 0; j < radius; ++j) {
      padded[c][radius - 1 - j] = padded[c][radius + Reflect101(-1 - static_cast<ptrdiff_t>(j), width)];
      padded[c][radius + width + j] = padded[c][radius + Reflect101(static_cast<ptrdiff_t>(width + j), width)];
    }
  }
}

}  // namespace
}  // namespace ul::kernels
#endif  // UL_KERNELS_GAUSSIAN_SMOOTH_SCALAR_

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/gaussian_smooth.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void SmoothImpl(const uint8_t* HWY_RESTRICT src, size_t src_stride, size_t width, size_t height,
                const float* HWY_RESTRICT taps, size_t radius, float* const planes[3], size_t plane_stride) {
  const hn::ScalableTag<float> df;
  const hn::Rebind<int32_t, decltype(df)> di;
  const hn::Rebind<uint8_t, decltype(df)> d8;
  const size_t lanes = hn::Lanes(df);
  const size_t count = 2 * radius + 1;
  const size_t row_len = 3 * width, padded_len = width + 2 * radius;
  std::vector<float> vrow(row_len), padded_buffer(3 * padded_len);
  float* const padded[3] = {padded_buffer.data(), padded_buffer.data() + padded_len,
                            padded_buffer.data() + 2 * padded_len};
  std::vector<const uint8_t*> rows(count);
  for (size_t y = 0; y < height; ++y) {
    SourceRows(src, src_stride, height, radius, y, rows.data());
    size_t x = 0;
    for (; x + lanes <= row_len; x += lanes) {
      auto acc = hn::Mul(hn::Set(df, taps[0]), hn::ConvertTo(df, hn::PromoteTo(di, hn::LoadU(d8, rows[0] + x))));
      for (size_t i = 1; i < count; ++i) {
        const auto v = hn::ConvertTo(df, hn::PromoteTo(di, hn::LoadU(d8, rows[i] + x)));
        acc = hn::Add(acc, hn::Mul(hn::Set(df, taps[i]), v));  // Mul then Add, never MulAdd
      }
      hn::StoreU(acc, df, vrow.data() + x);
    }
    for (; x < row_len; ++x) vrow[x] = VerticalSum(rows.data(), taps, count, x);
    size_t split = 0;
    for (; split + lanes <= width; split += lanes) {
      hn::Vec<decltype(df)> v0, v1, v2;
      hn::LoadInterleaved3(df, vrow.data() + 3 * split, v0, v1, v2);
      hn::StoreU(v0, df, padded[0] + radius + split);
      hn::StoreU(v1, df, padded[1] + radius + split);
      hn::StoreU(v2, df, padded[2] + radius + split);
    }
    SplitAndPad(vrow.data(), width, radius, split, padded);
    for (int c = 0; c < 3; ++c) {
      float* out = planes[c] + y * plane_stride;
      const float* in = padded[c];
      x = 0;
      for (; x + lanes <= width; x += lanes) {
        auto acc = hn::Mul(hn::Set(df, taps[0]), hn::LoadU(df, in + x));
        for (size_t j = 1; j < count; ++j) acc = hn::Add(acc, hn::Mul(hn::Set(df, taps[j]), hn::LoadU(df, in + x + j)));
        hn::StoreU(acc, df, out + x);
      }
      for (; x < width; ++x) out[x] = HorizontalSum(in, taps, count, x);
    }
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {
HWY_EXPORT(SmoothImpl);

void SmoothInterleaved3ToPlanes(const uint8_t* src, size_t src_stride, size_t width, size_t height,
                                const float* taps, size_t radius, float* const planes[3],
                                size_t plane_stride) {
  HWY_DYNAMIC_DISPATCH(SmoothImpl)(src, src_stride, width, height, taps, radius, planes, plane_stride);
}

void SmoothInterleaved3ToPlanesRef(const uint8_t* src, size_t src_stride, size_t width, size_t height,
                                   const float* taps, size_t radius, float* const planes[3],
                                   size_t plane_stride) {
  const size_t count = 2 * radius + 1;
  std::vector<const uint8_t*> rows(count);
  std::vector<float> vrow(3 * width);
  for (size_t y = 0; y < height; ++y) {
    SourceRows(src, src_stride, height, radius, y, rows.data());
    for (size_t x = 0; x < 3 * width; ++x) vrow[x] = VerticalSum(rows.data(), taps, count, x);
    for (int c = 0; c < 3; ++c) {
      for (size_t x = 0; x < width; ++x) {
        const auto column = [&](size_t j) {
          return vrow[3 * Reflect101(static_cast<ptrdiff_t>(x + j) - static_cast<ptrdiff_t>(radius), width) + c];
        };
        float acc = taps[0] * column(0);
        for (size_t j = 1; j < count; ++j) acc = acc + taps[j] * column(j);
        planes[c][y * plane_stride + x] = acc;
      }
    }
  }
}

}  // namespace ul::kernels
#endif

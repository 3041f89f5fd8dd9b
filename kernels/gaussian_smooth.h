// kernels/gaussian_smooth.h
// Gaussian smoothing before the Felzenszwalb-Huttenlocher grid graph (front end step 1): a
// separable filter over an interleaved 8-bit 3-channel image, written out as three float planes,
// which is the layout the edge-weight kernel reads (no separate convert and split passes).
#pragma once

#include <cstddef>
#include <cstdint>

namespace ul::kernels {

/// planes[c][y * plane_stride + x] = sum_j taps[j] * v(y, reflect(x + j - radius), c), where
/// v(y, x, c) = sum_i taps[i] * float(src[reflect(y + i - radius) * src_stride + 3 * x + c]),
/// i, j = 0..2 * radius; each sum is accumulated in index order as separate IEEE multiplies and
/// adds (no fused multiply-add), so every target gives EXACTLY the bits of
/// SmoothInterleaved3ToPlanesRef. reflect is OpenCV's BORDER_REFLECT_101 (... 2 1 | 0 1 2 ...).
/// `taps` holds 2 * radius + 1 weights (any values; a normalised Gaussian in practice).
/// width, height >= 1. Planes must not overlap `src` or each other.
void SmoothInterleaved3ToPlanes(const uint8_t* src, size_t src_stride, size_t width, size_t height,
                                const float* taps, size_t radius, float* const planes[3],
                                size_t plane_stride);

/// Scalar reference of SmoothInterleaved3ToPlanes (the definition above, pixel by pixel).
void SmoothInterleaved3ToPlanesRef(const uint8_t* src, size_t src_stride, size_t width, size_t height,
                                   const float* taps, size_t radius, float* const planes[3],
                                   size_t plane_stride);

/// BORDER_REFLECT_101 index into [0, n) (n >= 1; any i, also far outside).
size_t Reflect101(ptrdiff_t i, size_t n);

}  // namespace ul::kernels

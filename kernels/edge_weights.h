// kernels/edge_weights.h
// Quantised edge weights of the Felzenszwalb-Huttenlocher grid graph (front end step 1): the
// Euclidean distance of two smoothed colours, scaled and rounded to an integer for counting sort.
#pragma once

#include <cstddef>
#include <cmath>
#include <cstdint>

namespace ul::kernels {

/// out[i] = (uint16) trunc(sqrt(d0^2 + d1^2 + d2^2) * scale + 0.5) with dc = ac[i] - bc[i]:
/// the products and sums are separate IEEE float operations (no fused multiply-add), so every
/// target gives the same bits as EdgeWeightsRef. Callers keep the result below 65536 (colours in
/// 0..255 and scale <= 128). Arrays may be unaligned; `out` must not alias the inputs.
void EdgeWeights(const float* a0, const float* a1, const float* a2, const float* b0,
                 const float* b1, const float* b2, size_t n, float scale, uint16_t* out);

/// Scalar reference of EdgeWeights (one element at a time).
void EdgeWeightsRef(const float* a0, const float* a1, const float* a2, const float* b0,
                    const float* b1, const float* b2, size_t n, float scale, uint16_t* out);

/// The scalar formula of one weight (colour differences d0..d2), shared by the reference, the
/// vector tails and the segmentation's reference edge list.
inline uint16_t EdgeWeightScalar(float d0, float d1, float d2, float scale) {
  const float s0 = d0 * d0, s1 = d1 * d1, s2 = d2 * d2;
  const float sum = (s0 + s1) + s2;
  return static_cast<uint16_t>(static_cast<int32_t>(std::sqrt(sum) * scale + 0.5f));
}

}  // namespace ul::kernels

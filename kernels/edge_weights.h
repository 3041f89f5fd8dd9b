// kernels/edge_weights.h
// Edge weights of the Felzenszwalb-Huttenlocher grid graph (front end step 1): the Euclidean
// distance between two smoothed colours, for a row of pixel pairs at a time.
#pragma once

#include <cstddef>
#include <cstdint>

namespace ul::kernels {

/// out[i] = sqrt((a0[i]-b0[i])^2 + (a1[i]-b1[i])^2 + (a2[i]-b2[i])^2), evaluated as separate IEEE
/// float operations in that order (no fused multiply-add; sqrt is correctly rounded), so every
/// target gives the same bits as EdgeWeightsRef. Arrays may be unaligned; `out` must not alias.
void EdgeWeights(const float* a0, const float* a1, const float* a2, const float* b0,
                 const float* b1, const float* b2, size_t n, float* out);

/// Scalar reference of EdgeWeights (one element at a time).
void EdgeWeightsRef(const float* a0, const float* a1, const float* a2, const float* b0,
                    const float* b1, const float* b2, size_t n, float* out);

/// The scalar formula of one weight (colour differences d0..d2), shared by the reference, the
/// vector tails and the segmentation's reference edge list. Out of line, in a file compiled
/// without floating-point contraction, so no caller's target flags can fuse its operations.
float EdgeWeightScalar(float d0, float d1, float d2);

}  // namespace ul::kernels

// kernels/centre_distances.h
// Squared Euclidean distances from one standardised feature to vocabulary centres (SPEC section
// 2, step 6: nearest word): the inner loop of the seeded exact quantiser (engine/learn/quantiser.cc).
#pragma once

#include <cstddef>
#include <cstdint>

namespace ul::kernels {

/// Row stride of the padded layout, in floats: a feature of `dim` floats is stored in
/// PaddedCentreDim(dim) floats, the rest zero, so every target runs whole vectors (the widest,
/// AVX-512, holds 16 floats). 35-d features take 48 floats (192 bytes, three cache lines).
inline constexpr size_t kCentreAlignFloats = 16;
constexpr size_t PaddedCentreDim(size_t dim) {
  return (dim + kCentreAlignFloats - 1) / kCentreAlignFloats * kCentreAlignFloats;
}

/// out[i] = sum_k (q[k] - rows[ids[i] * stride + k])^2 over k < stride, for i < n. `stride` is
/// a multiple of kCentreAlignFloats; q and every row hold `dim` <= stride values, zero-padded to
/// the stride (padding adds 0). Each distance has the bits of SquaredDistancesAll's for the same
/// pair, whatever n, ids or i (the seeded search relies on it to break ties the same way as a
/// full scan): the padding lets a target skip whole zero vectors only where that adds exactly
/// nothing. Targets differ in summation order (vector width, fused multiply-add): within
/// stride * eps relative of SquaredDistancesRef. Unaligned pointers are fine.
void SquaredDistances(const float* q, const float* rows, size_t stride, size_t dim, const uint32_t* ids,
                      size_t n, float* out);

/// SquaredDistances for rows 0..n-1 (ids = 0, 1, ..., n-1), without an id array: the full scan.
void SquaredDistancesAll(const float* q, const float* rows, size_t stride, size_t n, float* out);

/// The full scan's layout: centres transposed in blocks of kCentreAlignFloats, block b holding
/// for each dimension k < dim the values of centres 16b .. 16b + 15 (blocks[(b * dim + k) * 16
/// + j]; pad beyond the last centre with +infinity so that padding is never nearest).
/// out[16b + j] = squared distance from q (dim floats) to centre 16b + j, for num_blocks blocks;
/// returns the smallest of them. Lanes are centres, so no horizontal sums: about four times
/// fewer operations per centre than SquaredDistances, but another summation order, so the bits
/// may differ from it (both within dim * eps relative of the exact sum).
float SquaredDistancesBlocked(const float* q, const float* blocks, size_t dim, size_t num_blocks, float* out);

/// Scalar reference of SquaredDistancesBlocked, summing k in order.
float SquaredDistancesBlockedRef(const float* q, const float* blocks, size_t dim, size_t num_blocks, float* out);

/// Scalar reference of SquaredDistances (ids == nullptr: rows 0..n-1), summing k in order.
void SquaredDistancesRef(const float* q, const float* rows, size_t stride, const uint32_t* ids,
                         size_t n, float* out);

}  // namespace ul::kernels

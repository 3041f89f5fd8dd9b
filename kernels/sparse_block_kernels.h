// kernels/sparse_block_kernels.h
// The two SIMD loops of sparse_exact (kernels/sparse_exact.h; SPEC section 4): adding a patch's
// correction rows into blocks of exemplar accumulators, and listing the reached exemplars'
// log-likelihoods. Exemplars sit in slots, kSparseBlock consecutive slots a block (one AVX-512
// vector of doubles, two AVX2 vectors, ...); a correction entry is one block's row of
// kSparseBlock deltas (+0.0 in the lanes it does not reach) and the mask of the lanes it
// reaches. Plain scalar references of both are in tests/kernels/sparse_block_kernels_test.cc.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace ul::kernels {

inline constexpr uint32_t kSparseBlock = 8;

/// A correction entry: block index << 8 | lane mask (bit j: slot kSparseBlock * block + j).
inline constexpr uint32_t SparseEntry(uint32_t block, uint8_t mask) { return block << 8 | mask; }
inline constexpr uint32_t kMaxSparseBlocks = 1u << 24;

/// A run of entries [begin, end) of one index: a bundle or a pair fix (kernels/sparse_exact.h).
struct SparseEntryRange {
  uint32_t begin, end;
};

/// For every entry k of `ranges`, in order: acc[8b + j] += delta[8k + j] for all lanes j (b the
/// entry's block; lanes it does not reach add +0.0); a block reached for the first time
/// (block_mask[b] == 0) is appended to `listed`; block_mask[b] |= the entry's mask. Returns the
/// new count of `listed` (starting from `num_listed`). `listed` needs room for every entry.
size_t AccumulateSparseBlocks(std::span<const SparseEntryRange> ranges, const uint32_t* entries,
                              const double* delta, double* acc, uint8_t* block_mask,
                              uint32_t* listed, size_t num_listed);

/// For each listed block b, for each lane j set in block_mask[b] (slot s = 8b + j), in lane
/// order: ids[n] = exemplar_of_slot[s], values[n] = (constant_of_slot[s] + offset) + acc[s];
/// then acc[8b .. 8b + 7] = +0.0 and block_mask[b] = 0, ready for the next patch. Returns n.
/// `ids` and `values` need kSparseBlock entries of room past the last one written.
size_t ListSparseBlocks(std::span<const uint32_t> listed, const double* constant_of_slot,
                        const uint32_t* exemplar_of_slot, double offset, double* acc,
                        uint8_t* block_mask, uint32_t* ids, double* values);

}  // namespace ul::kernels

// kernels/sparse_block_kernels.h
// The two SIMD loops of sparse_exact (kernels/sparse_exact.h; SPEC section 4): adding a patch's
// corrections into blocks of exemplar accumulators, and listing the reached exemplars'
// log-likelihoods. Exemplars sit in slots, kSparseBlock consecutive slots a block (one AVX-512
// vector of doubles, two AVX2 vectors, ...); a correction entry is a block and the mask of the
// lanes it reaches, and its deltas are popcount(mask) values of a value stream from the entry's
// own offset, in lane order (expanded to a row of kSparseBlock, +0.0 in the lanes it does not
// reach, so that the index keeps 8 bytes per correction, not 64 per entry). Plain scalar
// references of both are in tests/kernels/sparse_block_kernels_test.cc.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace ul::kernels {

inline constexpr uint32_t kSparseBlock = 8;

/// A correction entry: its block and lane mask (bit j: slot kSparseBlock * block + j), and where
/// its deltas start in the value stream (each entry its own offset, so that no entry's address
/// waits on the entries before it).
struct SparseEntry {
  uint32_t block_and_mask;  ///< block << 8 | mask
  uint32_t value;
  static constexpr uint32_t Pack(uint32_t block, uint8_t mask) { return block << 8 | mask; }
};
inline constexpr uint32_t kMaxSparseBlocks = 1u << 24;

/// A run of entries [begin, end) of one index: a bundle or a pair fix (kernels/sparse_exact.h).
struct SparseEntryRange {
  uint32_t begin, end;
};

/// Bytes of a block-touched array for `num_blocks` blocks: rounded up for whole-vector scans.
inline constexpr size_t SparseTouchedBytes(size_t num_blocks) { return (num_blocks + 63) / 64 * 64; }

/// Entries copied at a time when a patch's runs are gathered into one list: an index keeps this
/// many entries of padding past its last run.
inline constexpr uint32_t kSparseGatherChunk = 16;

/// For every entry k of `ranges`, in order, its block b and mask m: acc[8b + j] += the entry's
/// delta for each lane j in m, and += +0.0 for the others; touched[b] = 1. The runs are first
/// gathered into `flat` by whole chunks, so that the adds run as one loop (a loop per run
/// mispredicts its exit on most runs, which are a few entries long): `entries` must be readable
/// kSparseGatherChunk entries past every range's end, `values` kSparseBlock deltas past every
/// entry's own (narrower targets load whole vectors of them), and `flat` needs room for all the
/// ranges' entries plus kSparseGatherChunk.
void AccumulateSparseBlocks(std::span<const SparseEntryRange> ranges, const SparseEntry* entries,
                            const double* values, double* acc, uint8_t* touched, SparseEntry* flat);

/// For each touched block b (touched[b] != 0, ascending), for each lane j whose sum acc[s] is
/// not zero (s = 8b + j), in lane order: ids[n] = exemplar_of_slot[s], values[n] =
/// (constant_of_slot[s] + offset) + acc[s]; then acc[8b .. 8b + 7] = +0.0 and every touched
/// byte 0, ready for the next patch. Returns n. (A lane whose corrections sum to zero is left
/// out: its log-likelihood is constant + offset, exactly what the unlisted ones have.)
/// `touched` has SparseTouchedBytes(num_blocks) bytes; `ids` and `values` need kSparseBlock
/// entries of room past the last one written.
size_t ListSparseBlocks(size_t num_blocks, uint8_t* touched, const double* constant_of_slot,
                        const uint32_t* exemplar_of_slot, double offset, double* acc, uint32_t* ids,
                        double* values);

}  // namespace ul::kernels

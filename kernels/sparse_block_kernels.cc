// kernels/sparse_block_kernels.cc
// Per-target loops of sparse_exact's blocked accumulation and listing (see the header; cost
// model in kernels/sparse_exact.h).
#include "kernels/sparse_block_kernels.h"

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/sparse_block_kernels.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DD = hn::ScalableTag<double>;

#if HWY_TARGET > HWY_AVX3 && HWY_TARGET != HWY_SCALAR
// Vectors of N = 2 or 4 doubles (SSE4, AVX2, ...): for each pattern m of a vector's N lanes,
// the lanes the expansion and the compression take. expand[m][j]: the row's lane j takes the
// compact value of that rank (the lanes outside m are zeroed after); compress[m][i]: output lane
// i takes m's i-th set lane. Namespace-level tables: Highway 1.0.3's own for Compress and
// CompressStore are function-local arrays that GCC copies onto the stack on every call (a `rep
// movs` per call: perf put the listing at 53% of the kernel on AVX2, and the kernel ran below the
// scalar build's rate: 168k against 279k random patches/s).
template <size_t N>
struct LanePatterns {
  int64_t expand[1 << N][N] = {};
  int64_t compress[1 << N][N] = {};
  int32_t compress32[1 << N][N] = {};
  constexpr LanePatterns() {
    for (size_t m = 0; m < (size_t{1} << N); ++m) {
      for (size_t j = 0, rank = 0; j < N; ++j) {
        if (!(m >> j & 1)) continue;
        expand[m][j] = static_cast<int64_t>(rank);
        compress[m][rank] = static_cast<int64_t>(j);
        compress32[m][rank] = static_cast<int32_t>(j);
        ++rank;
      }
    }
  }
};
constexpr size_t kLanes = hn::MaxLanes(DD());
static_assert(kLanes == 2 || kLanes == 4);
constexpr LanePatterns<kLanes> kLanePatterns;
#endif

// acc[0 .. 7] += the entry's row: `value` holds its popcount(mask) deltas in lane order, and the
// lanes outside the mask add +0.0.
HWY_INLINE void AddExpandedRow(DD d, const double* HWY_RESTRICT value, uint32_t mask, double* HWY_RESTRICT acc) {
#if HWY_TARGET <= HWY_AVX3
  // One vector a block: AVX-512's expanding load reads exactly the entry's deltas into the
  // mask's lanes and zeros the rest (Highway 1.0.3 has no Expand; measured faster than a full
  // load and a permutation, which splits a cache line on most entries).
  const hn::Vec512<double> row{_mm512_maskz_expandloadu_pd(static_cast<__mmask8>(mask), value)};
  hn::Store(hn::Add(hn::Load(d, acc), row), d, acc);
#elif HWY_TARGET == HWY_SCALAR
  (void)d;
  for (uint32_t j = 0, rank = 0; j < kSparseBlock; ++j) {
    const bool in_mask = mask >> j & 1;
    acc[j] += in_mask ? value[rank] : 0.0;
    rank += in_mask;
  }
#else
  // Per vector of the block: the next deltas loaded whole (the value stream is padded past its
  // end), permuted into the pattern's lanes and the others zeroed, all in registers (a row built
  // in memory by scalar stores cannot be forwarded to the vector loads that read it).
  for (size_t j = 0; j < kSparseBlock; j += kLanes) {
    const uint8_t bits = static_cast<uint8_t>(mask >> j & ((1u << kLanes) - 1));
    const auto compact = hn::LoadU(d, value);
    const auto row = hn::IfThenElseZero(hn::LoadMaskBits(d, &bits),
                                        hn::TableLookupLanes(compact, hn::SetTableIndices(d, kLanePatterns.expand[bits])));
    hn::Store(hn::Add(hn::Load(d, acc + j), row), d, acc + j);
    value += hwy::PopCount(bits);
  }
#endif
}

void AccumulateSparseBlocksImpl(const SparseEntryRange* ranges, size_t num_ranges,
                                const SparseEntry* HWY_RESTRICT entries, const double* HWY_RESTRICT values,
                                double* HWY_RESTRICT acc, uint8_t* HWY_RESTRICT touched,
                                SparseEntry* HWY_RESTRICT flat) {
  static_assert(sizeof(SparseEntry) == sizeof(uint64_t));
  const DD d;
  const hn::ScalableTag<uint64_t> d64;
  const size_t N64 = hn::Lanes(d64);
  // Gather: whole chunks (two 64-byte copies on AVX-512), so that runs of up to a chunk, most of
  // them, take no branch of their own.
  SparseEntry* end = flat;
  for (size_t r = 0; r < num_ranges; ++r) {
    const auto* from = reinterpret_cast<const uint64_t*>(entries + ranges[r].begin);
    auto* to = reinterpret_cast<uint64_t*>(end);
    const uint32_t n = ranges[r].end - ranges[r].begin;
    uint32_t i = 0;
    do {
      for (size_t j = 0; j < kSparseGatherChunk; j += N64) hn::StoreU(hn::LoadU(d64, from + i + j), d64, to + i + j);
      i += kSparseGatherChunk;
    } while (i < n);
    end += n;
  }
  for (const SparseEntry* e = flat; e != end; ++e) {
    const uint32_t b = e->block_and_mask >> 8;
    touched[b] = 1;  // a plain store: no entry waits on another's
    AddExpandedRow(d, values + e->value, e->block_and_mask & 0xFF, acc + size_t{b} * kSparseBlock);
  }
}

size_t ListSparseBlocksImpl(size_t num_blocks, uint8_t* HWY_RESTRICT touched,
                            const double* HWY_RESTRICT constant_of_slot,
                            const uint32_t* HWY_RESTRICT exemplar_of_slot, double offset,
                            double* HWY_RESTRICT acc, uint32_t* HWY_RESTRICT ids, double* HWY_RESTRICT values) {
  const DD d;
  const hn::Rebind<uint32_t, DD> du;
  const hn::ScalableTag<uint8_t> d8;
  const size_t N = hn::Lanes(d), N8 = hn::Lanes(d8);
  const auto vo = hn::Set(d, offset);
  size_t n = 0;
  // The touched blocks, a vector of flags at a time (N8 <= 64 lanes: one 64-bit word of bits).
  for (size_t first = 0; first < num_blocks; first += N8) {
    const auto flags = hn::LoadU(d8, touched + first);
    if (hn::AllTrue(d8, hn::Eq(flags, hn::Zero(d8)))) continue;
    uint64_t blocks = 0;
    hn::StoreMaskBits(d8, hn::Ne(flags, hn::Zero(d8)), reinterpret_cast<uint8_t*>(&blocks));
    hn::StoreU(hn::Zero(d8), d8, touched + first);
    for (; blocks != 0; blocks &= blocks - 1) {
      const size_t b = first + static_cast<size_t>(hwy::Num0BitsBelowLS1Bit_Nonzero64(blocks));
      for (size_t j = 0; j < kSparseBlock; j += N) {
        const size_t s = b * kSparseBlock + j;
        const auto sum = hn::Load(d, acc + s);
        const auto listed = hn::Ne(sum, hn::Zero(d));
        uint64_t bits = 0;
        hn::StoreMaskBits(d, listed, reinterpret_cast<uint8_t*>(&bits));
        // The same sum, in the same order, as the scalar (K_i + offset) + corrections.
        const auto v = hn::Add(hn::Add(hn::Load(d, constant_of_slot + s), vo), sum);
        hn::Store(hn::Zero(d), d, acc + s);
#if HWY_TARGET <= HWY_AVX3
        // Compressed in registers and stored whole (the callers leave kSparseBlock entries of
        // room): AVX-512's compress-to-memory forms are far slower on Intel cores, and
        // Highway 1.0.3's CompressStore uses them (measured: the whole kernel ~5% faster).
        const auto k = static_cast<__mmask8>(bits);
        const __m256i slot_ids = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(exemplar_of_slot + s));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(ids + n), _mm256_maskz_compress_epi32(k, slot_ids));
        _mm512_storeu_pd(values + n, _mm512_maskz_compress_pd(k, v.raw));
        n += static_cast<size_t>(hwy::PopCount(bits));
#elif HWY_TARGET == HWY_SCALAR
        (void)du;
        ids[n] = exemplar_of_slot[s];
        hn::StoreU(v, d, values + n);
        n += bits & 1;
#else
        // The same in registers with the namespace-level permutations, stored whole.
        const auto pattern = static_cast<uint8_t>(bits);
        hn::StoreU(hn::TableLookupLanes(hn::LoadU(du, exemplar_of_slot + s),
                                        hn::SetTableIndices(du, kLanePatterns.compress32[pattern])),
                   du, ids + n);
        hn::StoreU(hn::TableLookupLanes(v, hn::SetTableIndices(d, kLanePatterns.compress[pattern])), d, values + n);
        n += hwy::PopCount(pattern);
#endif
      }
    }
  }
  return n;
}

}  // namespace HWY_NAMESPACE
}  // namespace ul::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::kernels {

HWY_EXPORT(AccumulateSparseBlocksImpl);
HWY_EXPORT(ListSparseBlocksImpl);

void AccumulateSparseBlocks(std::span<const SparseEntryRange> ranges, const SparseEntry* entries,
                            const double* values, double* acc, uint8_t* touched, SparseEntry* flat) {
  HWY_DYNAMIC_DISPATCH(AccumulateSparseBlocksImpl)(ranges.data(), ranges.size(), entries, values, acc, touched, flat);
}

size_t ListSparseBlocks(size_t num_blocks, uint8_t* touched, const double* constant_of_slot,
                        const uint32_t* exemplar_of_slot, double offset, double* acc, uint32_t* ids,
                        double* values) {
  return HWY_DYNAMIC_DISPATCH(ListSparseBlocksImpl)(num_blocks, touched, constant_of_slot, exemplar_of_slot,
                                                    offset, acc, ids, values);
}

}  // namespace ul::kernels
#endif  // HWY_ONCE

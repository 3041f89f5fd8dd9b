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

size_t AccumulateSparseBlocksImpl(const SparseEntryRange* ranges, size_t num_ranges,
                                  const uint32_t* HWY_RESTRICT entries, const double* HWY_RESTRICT delta,
                                  double* HWY_RESTRICT acc, uint8_t* HWY_RESTRICT block_mask,
                                  uint32_t* HWY_RESTRICT listed, size_t n) {
  const DD d;
  const size_t N = hn::Lanes(d);
  for (size_t r = 0; r < num_ranges; ++r) {
    for (uint32_t k = ranges[r].begin; k < ranges[r].end; ++k) {
      const uint32_t entry = entries[k];
      const uint32_t b = entry >> 8;
      // Listed on its first touch, without a branch: the slot is overwritten until n moves.
      listed[n] = b;
      n += block_mask[b] == 0;
      block_mask[b] |= static_cast<uint8_t>(entry);
      double* a = acc + size_t{b} * kSparseBlock;
      const double* row = delta + size_t{k} * kSparseBlock;
      for (size_t j = 0; j < kSparseBlock; j += N) hn::Store(hn::Add(hn::Load(d, a + j), hn::Load(d, row + j)), d, a + j);
    }
  }
  return n;
}

size_t ListSparseBlocksImpl(const uint32_t* HWY_RESTRICT listed, size_t num_listed,
                            const double* HWY_RESTRICT constant_of_slot,
                            const uint32_t* HWY_RESTRICT exemplar_of_slot, double offset,
                            double* HWY_RESTRICT acc, uint8_t* HWY_RESTRICT block_mask,
                            uint32_t* HWY_RESTRICT ids, double* HWY_RESTRICT values) {
  const DD d;
  const hn::Rebind<uint32_t, DD> du;
  const size_t N = hn::Lanes(d);
  const auto vo = hn::Set(d, offset);
  size_t n = 0;
  for (size_t i = 0; i < num_listed; ++i) {
    const uint32_t b = listed[i];
    const uint32_t mask = block_mask[b];
    block_mask[b] = 0;
    for (size_t j = 0; j < kSparseBlock; j += N) {
      const size_t s = size_t{b} * kSparseBlock + j;
      const uint64_t bits = mask >> j;  // LoadMaskBits keeps the low N bits (8 readable bytes)
      const auto m = hn::LoadMaskBits(d, reinterpret_cast<const uint8_t*>(&bits));
      const auto mu = hn::LoadMaskBits(du, reinterpret_cast<const uint8_t*>(&bits));
      // The same sum, in the same order, as the scalar (K_i + offset) + corrections.
      const auto v = hn::Add(hn::Add(hn::Load(d, constant_of_slot + s), vo), hn::Load(d, acc + s));
      hn::Store(hn::Zero(d), d, acc + s);
      hn::CompressStore(hn::LoadU(du, exemplar_of_slot + s), mu, du, ids + n);
      n += hn::CompressStore(v, m, d, values + n);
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

size_t AccumulateSparseBlocks(std::span<const SparseEntryRange> ranges, const uint32_t* entries,
                              const double* delta, double* acc, uint8_t* block_mask,
                              uint32_t* listed, size_t num_listed) {
  return HWY_DYNAMIC_DISPATCH(AccumulateSparseBlocksImpl)(ranges.data(), ranges.size(), entries, delta, acc,
                                                          block_mask, listed, num_listed);
}

size_t ListSparseBlocks(std::span<const uint32_t> listed, const double* constant_of_slot,
                        const uint32_t* exemplar_of_slot, double offset, double* acc,
                        uint8_t* block_mask, uint32_t* ids, double* values) {
  return HWY_DYNAMIC_DISPATCH(ListSparseBlocksImpl)(listed.data(), listed.size(), constant_of_slot,
                                                    exemplar_of_slot, offset, acc, block_mask, ids, values);
}

}  // namespace ul::kernels
#endif  // HWY_ONCE

// sparse_exact's two SIMD loops (kernels/sparse_block_kernels.h) against plain scalar loops of
// their definitions, once per compiled Highway target, on random entries: the same sums to the
// bit (one add per lane, in entry order), the same blocks listed in first-touch order, the
// same lanes written in block then lane order, and the scratch left zeroed for the next patch.
#include "kernels/sparse_block_kernels.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "hwy/aligned_allocator.h"
#include "hwy/tests/hwy_gtest.h"

namespace ul::kernels {
namespace {

class SparseBlockKernelsTest : public hwy::TestWithParamTarget {};
HWY_TARGET_INSTANTIATE_TEST_SUITE_P(SparseBlockKernelsTest);

TEST_P(SparseBlockKernelsTest, MatchScalarDefinitions) {
  std::mt19937_64 rng(7);
  for (uint32_t num_blocks : {1u, 2u, 5u, 40u}) {
    const size_t slots = size_t{num_blocks} * kSparseBlock;
    // Random entries (masks never empty, as the index builds them), in a few ranges.
    const uint32_t num_entries = 3 * num_blocks + 1;
    std::vector<uint32_t> entries;
    auto delta = hwy::AllocateAligned<double>(size_t{num_entries} * kSparseBlock);
    for (uint32_t k = 0; k < num_entries; ++k) {
      const uint32_t block = std::uniform_int_distribution<uint32_t>(0, num_blocks - 1)(rng);
      const auto mask = static_cast<uint8_t>(std::uniform_int_distribution<uint32_t>(1, 255)(rng));
      entries.push_back(SparseEntry(block, mask));
      for (uint32_t j = 0; j < kSparseBlock; ++j) {
        delta[size_t{k} * kSparseBlock + j] = mask >> j & 1 ? std::normal_distribution<double>(0, 3)(rng) : 0.0;
      }
    }
    const std::vector<SparseEntryRange> ranges = {{0, num_entries / 2}, {num_entries / 2, num_entries / 2},
                                                  {num_entries / 2, num_entries}};
    std::vector<double> constant(slots);
    std::vector<uint32_t> exemplar_of_slot(slots);
    for (size_t s = 0; s < slots; ++s) {
      constant[s] = -100.0 * std::uniform_real_distribution<double>(0, 1)(rng);
      exemplar_of_slot[s] = static_cast<uint32_t>((s * 7919) % (slots + 3));
    }
    auto constant_aligned = hwy::AllocateAligned<double>(slots);
    std::copy(constant.begin(), constant.end(), constant_aligned.get());
    const double offset = -3.25;

    // Scalar definitions.
    std::vector<double> want_acc(slots, 0.0);
    std::vector<uint8_t> want_mask(num_blocks, 0);
    std::vector<uint32_t> want_listed;
    for (const SparseEntryRange& r : ranges) {
      for (uint32_t k = r.begin; k < r.end; ++k) {
        const uint32_t b = entries[k] >> 8;
        if (want_mask[b] == 0) want_listed.push_back(b);
        want_mask[b] |= static_cast<uint8_t>(entries[k]);
        for (uint32_t j = 0; j < kSparseBlock; ++j) want_acc[b * kSparseBlock + j] += delta[size_t{k} * kSparseBlock + j];
      }
    }
    std::vector<uint32_t> want_ids;
    std::vector<double> want_values;
    for (uint32_t b : want_listed) {
      for (uint32_t j = 0; j < kSparseBlock; ++j) {
        if ((want_mask[b] >> j & 1) == 0) continue;
        const size_t s = size_t{b} * kSparseBlock + j;
        want_ids.push_back(exemplar_of_slot[s]);
        want_values.push_back((constant[s] + offset) + want_acc[s]);
      }
    }

    auto acc = hwy::AllocateAligned<double>(slots);
    std::fill(acc.get(), acc.get() + slots, 0.0);
    std::vector<uint8_t> mask(num_blocks, 0);
    std::vector<uint32_t> listed(num_entries + 1);
    const size_t n_listed = AccumulateSparseBlocks(ranges, entries.data(), delta.get(), acc.get(), mask.data(),
                                                   listed.data(), 0);
    ASSERT_EQ(std::vector<uint32_t>(listed.begin(), listed.begin() + n_listed), want_listed);
    EXPECT_EQ(mask, want_mask);
    for (size_t s = 0; s < slots; ++s) EXPECT_EQ(acc[s], want_acc[s]) << "slot " << s;

    std::vector<uint32_t> ids(want_ids.size() + kSparseBlock);
    std::vector<double> values(want_ids.size() + kSparseBlock);
    const size_t n = ListSparseBlocks({listed.data(), n_listed}, constant_aligned.get(), exemplar_of_slot.data(),
                                      offset, acc.get(), mask.data(), ids.data(), values.data());
    ASSERT_EQ(n, want_ids.size());
    for (size_t i = 0; i < n; ++i) {
      EXPECT_EQ(ids[i], want_ids[i]) << i;
      EXPECT_EQ(values[i], want_values[i]) << i;
    }
    for (size_t s = 0; s < slots; ++s) EXPECT_EQ(acc[s], 0.0) << "slot " << s << " not reset";
    EXPECT_EQ(mask, std::vector<uint8_t>(num_blocks, 0));
  }
}

}  // namespace
}  // namespace ul::kernels

// sparse_exact's two SIMD loops (kernels/sparse_block_kernels.h) against plain scalar loops of
// their definitions, once per compiled Highway target, on random entries: the same sums to the
// bit (one add per lane, in entry order, +0.0 off the mask), the same lanes written (non-zero
// sums of touched blocks, in block then lane order; some entries cancel an earlier one so that
// reached lanes summing to zero occur), and the scratch left zeroed for the next patch.
#include "kernels/sparse_block_kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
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
  for (uint32_t num_blocks : {1u, 2u, 5u, 40u, 130u}) {
    const size_t slots = size_t{num_blocks} * kSparseBlock;
    // Random entries (masks never empty, as the index builds them), in a few ranges.
    const uint32_t num_entries = 3 * num_blocks + 1;
    std::vector<SparseEntry> entries;
    std::vector<double> values;
    std::vector<std::vector<double>> rows;  // each entry's deltas as a full row (0 off the mask)
    for (uint32_t k = 0; k < num_entries; ++k) {
      const bool cancel = k > 0 && k % 5 == 0;  // the previous entry again, negated
      const uint32_t block = cancel ? entries.back().block_and_mask >> 8
                                    : std::uniform_int_distribution<uint32_t>(0, num_blocks - 1)(rng);
      const auto mask = cancel ? static_cast<uint8_t>(entries.back().block_and_mask)
                               : static_cast<uint8_t>(std::uniform_int_distribution<uint32_t>(1, 255)(rng));
      std::vector<double> row(kSparseBlock, 0.0);
      for (uint32_t j = 0; j < kSparseBlock; ++j) {
        if (mask >> j & 1) row[j] = cancel ? -rows.back()[j] : std::normal_distribution<double>(0, 3)(rng);
      }
      entries.push_back({SparseEntry::Pack(block, mask), static_cast<uint32_t>(values.size())});
      for (uint32_t j = 0; j < kSparseBlock; ++j) {
        if (mask >> j & 1) values.push_back(row[j]);
      }
      rows.push_back(row);
    }
    // Ranges of 0 to 19 entries (within a gather chunk, a chunk exactly, several chunks).
    std::vector<SparseEntryRange> ranges;
    for (uint32_t begin = 0; begin < num_entries;) {
      const uint32_t end = std::min(num_entries, begin + std::uniform_int_distribution<uint32_t>(0, 19)(rng));
      ranges.push_back({begin, end});
      begin = end;
    }
    // The index's padding past its last run and its last deltas, which the gather and the
    // narrower targets' whole-vector loads read.
    entries.resize(entries.size() + kSparseGatherChunk, SparseEntry{0, 0});
    values.resize(values.size() + kSparseBlock, 0.0);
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
    std::vector<uint8_t> want_touched(SparseTouchedBytes(num_blocks), 0);
    for (const SparseEntryRange& r : ranges) {
      for (uint32_t k = r.begin; k < r.end; ++k) {
        const uint32_t b = entries[k].block_and_mask >> 8;
        want_touched[b] = 1;
        for (uint32_t j = 0; j < kSparseBlock; ++j) want_acc[b * kSparseBlock + j] += rows[k][j];
      }
    }
    std::vector<uint32_t> want_ids;
    std::vector<double> want_values;
    size_t reached_zero = 0;
    for (uint32_t b = 0; b < num_blocks; ++b) {
      for (uint32_t j = 0; j < kSparseBlock && want_touched[b]; ++j) {
        const size_t s = size_t{b} * kSparseBlock + j;
        if (want_acc[s] == 0.0) continue;
        want_ids.push_back(exemplar_of_slot[s]);
        want_values.push_back((constant[s] + offset) + want_acc[s]);
      }
    }
    for (const SparseEntry& e : entries) {  // reached lanes whose sum is zero: left out
      for (uint32_t j = 0; j < kSparseBlock; ++j) {
        reached_zero += (e.block_and_mask >> j & 1) && want_acc[(e.block_and_mask >> 8) * kSparseBlock + j] == 0.0;
      }
    }

    auto acc = hwy::AllocateAligned<double>(slots);
    std::fill(acc.get(), acc.get() + slots, 0.0);
    std::vector<uint8_t> touched(SparseTouchedBytes(num_blocks), 0);
    std::vector<SparseEntry> flat(num_entries + kSparseGatherChunk);
    AccumulateSparseBlocks(ranges, entries.data(), values.data(), acc.get(), touched.data(), flat.data());
    EXPECT_EQ(touched, want_touched);
    for (size_t s = 0; s < slots; ++s) EXPECT_EQ(acc[s], want_acc[s]) << "slot " << s;

    std::vector<uint32_t> ids(want_ids.size() + kSparseBlock);
    std::vector<double> listed_values(want_ids.size() + kSparseBlock);
    const size_t n = ListSparseBlocks(num_blocks, touched.data(), constant_aligned.get(), exemplar_of_slot.data(),
                                      offset, acc.get(), ids.data(), listed_values.data());
    ASSERT_EQ(n, want_ids.size());
    for (size_t i = 0; i < n; ++i) {
      EXPECT_EQ(ids[i], want_ids[i]) << i;
      EXPECT_EQ(listed_values[i], want_values[i]) << i;
    }
    for (size_t s = 0; s < slots; ++s) EXPECT_EQ(acc[s], 0.0) << "slot " << s << " not reset";
    EXPECT_EQ(touched, std::vector<uint8_t>(touched.size(), 0));
    if (num_blocks >= 40) {
      EXPECT_GT(reached_zero, 0u) << "no reached lane summed to zero: the case is not exercised";
    }
  }
}

}  // namespace
}  // namespace ul::kernels

// kernels/sparse_exact.cc
// Exact sparse evaluation: per-exemplar all-zero constant plus inverted-index corrections over
// the touched words (SPEC section 4; paper eqs. 11-12).
#include "kernels/sparse_exact.h"

#include <algorithm>
#include <stdexcept>

#include "kernels/base_levels.h"
#include "kernels/sparse_block_kernels.h"

namespace ul::kernels {
namespace {

// The placing order of the exemplars: a greedy chain, each next the unplaced exemplar sharing
// most postings (words off their base level) with the one placed last, ties to the lowest
// index; none sharing any, the lowest unplaced. Neighbours in it fill the blocks, so a posting
// list's exemplars fall into few blocks. `postings[q]`: word q's exemplars, ascending.
std::vector<uint32_t> ChainBySharedPostings(const std::vector<std::vector<uint32_t>>& postings, uint32_t E) {
  std::vector<std::vector<uint32_t>> words_of(E);
  for (uint32_t q = 0; q < postings.size(); ++q) {
    for (uint32_t e : postings[q]) words_of[e].push_back(q);
  }
  std::vector<uint32_t> order, shared(E, 0), candidates;
  std::vector<bool> placed(E, false);
  order.reserve(E);
  uint32_t first_unplaced = 0;
  for (uint32_t current = 0; order.size() < E;) {
    order.push_back(current);
    placed[current] = true;
    candidates.clear();
    for (uint32_t q : words_of[current]) {
      for (uint32_t e : postings[q]) {
        if (placed[e]) continue;
        if (shared[e]++ == 0) candidates.push_back(e);
      }
    }
    uint32_t best = E;
    for (uint32_t e : candidates) {
      if (best == E || shared[e] > shared[best] || (shared[e] == shared[best] && e < best)) best = e;
    }
    for (uint32_t e : candidates) shared[e] = 0;
    if (best == E) {
      while (first_unplaced < E && placed[first_unplaced]) ++first_unplaced;
      best = first_unplaced;
    }
    current = best;
  }
  return order;
}

}  // namespace

SparseExactIndex::SparseExactIndex(const ExemplarModel& model, const WordTermTables& tables)
    : tables_(tables) {
  const auto& ex = model.exemplars;
  const uint32_t V = ex.num_words;
  const uint32_t E = static_cast<uint32_t>(ex.num_exemplars());
  // Per word, its most frequent level (the base) and the exemplars off it.
  const std::vector<WordBaseLevel> base = BaseLevelPerWord(ex);
  std::vector<uint8_t> base_level(V);
  for (uint32_t q = 0; q < V; ++q) base_level[q] = base[q].level;
  std::vector<std::vector<uint32_t>> postings(V);
  for (uint32_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) {
      if (ex.level(e, q) != base_level[q]) postings[q].push_back(e);
    }
  }
  // d_q(l | state) - d_q(l | 0) at the base level: the part common to all exemplars.
  const auto base_delta = [&](uint32_t q, uint8_t state) {
    return double(tables.Row(state, q)[base_level[q]]) - double(tables.Row(0, q)[base_level[q]]);
  };
  // The rest, at level l.
  const auto extra = [&](uint32_t q, uint8_t state, uint8_t l) {
    return (double(tables.Row(state, q)[l]) - double(tables.Row(0, q)[l])) - base_delta(q, state);
  };

  const std::vector<uint32_t> order = ChainBySharedPostings(postings, E);
  num_blocks_ = (E + kSparseBlock - 1) / kSparseBlock;
  if (num_blocks_ > kMaxSparseBlocks) throw std::length_error("sparse_exact: too many exemplars");
  const size_t num_slots = size_t{num_blocks_} * kSparseBlock;
  exemplar_of_slot_.assign(num_slots, ~0u);
  std::vector<uint32_t> slot_of(E);
  const std::span<const double> constant = tables.ZeroObservationLogLik();
  constant_of_slot_ = hwy::AllocateAligned<double>(std::max<size_t>(num_slots, 1));
  std::fill(constant_of_slot_.get(), constant_of_slot_.get() + num_slots, 0.0);
  for (uint32_t s = 0; s < E; ++s) {
    exemplar_of_slot_[s] = order[s];
    slot_of[order[s]] = s;
    constant_of_slot_[s] = constant[order[s]];
  }

  bundles_.resize(V);
  std::vector<double> delta_rows;
  std::vector<std::pair<uint32_t, double>> corrections, merged;
  for (uint32_t q = 0; q < V; ++q) {
    Bundle& b = bundles_[q];
    b.parent = tables.Parent(q);
    // q observed with its parent not (state 2), every child not observed (state 1).
    corrections.clear();
    b.common = base_delta(q, 2);
    const auto add_word = [&](uint32_t w, uint8_t state) {
      for (uint32_t e : postings[w]) corrections.emplace_back(slot_of[e], extra(w, state, ex.level(e, w)));
    };
    add_word(q, 2);
    for (uint32_t c : tables.Children(q)) {
      b.common += base_delta(c, 1);
      add_word(c, 1);
    }
    // Stable: each exemplar's deltas are summed in a fixed order (q, then its children).
    std::stable_sort(corrections.begin(), corrections.end(),
                     [](const auto& x, const auto& y) { return x.first < y.first; });
    merged.clear();
    for (size_t i = 0; i < corrections.size();) {
      const uint32_t slot = corrections[i].first;
      double sum = 0.0;
      for (; i < corrections.size() && corrections[i].first == slot; ++i) sum += corrections[i].second;
      merged.emplace_back(slot, sum);
    }
    b.terms = static_cast<uint32_t>(merged.size());
    b.entries = AppendEntries(merged, &delta_rows);
    // q observed with its parent observed too: q at state 3 replaces q at 2 (its own bundle) and
    // q at 1 (its parent's), over q's own postings.
    b.pair_common = base_delta(q, 3) - base_delta(q, 2) - base_delta(q, 1);
    merged.clear();
    for (uint32_t e : postings[q]) {
      const uint8_t l = ex.level(e, q);
      merged.emplace_back(slot_of[e], extra(q, 3, l) - extra(q, 2, l) - extra(q, 1, l));
    }
    std::sort(merged.begin(), merged.end());
    b.pair_terms = static_cast<uint32_t>(merged.size());
    b.pair = AppendEntries(merged, &delta_rows);
  }
  entry_delta_ = hwy::AllocateAligned<double>(std::max<size_t>(delta_rows.size(), 1));
  std::copy(delta_rows.begin(), delta_rows.end(), entry_delta_.get());
}

SparseEntryRange SparseExactIndex::AppendEntries(std::span<const std::pair<uint32_t, double>> corrections,
                                                 std::vector<double>* delta_rows) {
  const SparseEntryRange range{static_cast<uint32_t>(entries_.size()), 0};
  for (size_t i = 0; i < corrections.size();) {
    const uint32_t block = corrections[i].first / kSparseBlock;
    uint8_t mask = 0;
    const size_t row = delta_rows->size();
    delta_rows->resize(row + kSparseBlock, 0.0);
    for (; i < corrections.size() && corrections[i].first / kSparseBlock == block; ++i) {
      const uint32_t lane = corrections[i].first % kSparseBlock;
      mask |= uint8_t(1u << lane);
      // + 0.0: a zero delta is +0.0, so a lane's sum is the unblocked kernel's to the bit.
      (*delta_rows)[row + lane] = corrections[i].second + 0.0;
    }
    entries_.push_back(SparseEntry(block, mask));
  }
  return {range.begin, static_cast<uint32_t>(entries_.size())};
}

void SparseExactIndex::Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const {
  const std::span<const double> constant = tables_.ZeroObservationLogLik();
  const uint32_t E = static_cast<uint32_t>(constant.size());
  // Which observed words have an observed parent: a bit per word, set and cleared here.
  thread_local std::vector<uint64_t> is_observed;
  if (is_observed.size() < tables_.num_words() / 64 + 1) is_observed.assign(tables_.num_words() / 64 + 1, 0);
  for (uint32_t q : observed) is_observed[q >> 6] |= uint64_t{1} << (q & 63);
  const auto observed_parent = [&](uint32_t q) {
    const int32_t p = bundles_[q].parent;
    return p >= 0 && (is_observed[uint32_t(p) >> 6] >> (uint32_t(p) & 63) & 1) != 0;
  };
  // The patch's runs of entries: each observed word's bundle, then its pair fix if its parent
  // is observed too.
  thread_local std::vector<SparseEntryRange> ranges;
  ranges.clear();
  double common = 0.0;
  uint64_t terms = observed.size();
  size_t num_entries = 0;
  for (uint32_t q : observed) {
    const Bundle& b = bundles_[q];
    common += b.common;
    terms += b.terms;
    ranges.push_back(b.entries);
    num_entries += b.entries.end - b.entries.begin;
    if (observed_parent(q)) {
      common += b.pair_common;
      terms += b.pair_terms;
      ranges.push_back(b.pair);
      num_entries += b.pair.end - b.pair.begin;
    }
  }
  for (uint32_t q : observed) is_observed[q >> 6] = 0;
  out->terms_evaluated = terms;

  // Block accumulators (+0.0) and masks (0) between calls; grown for the largest index seen.
  struct Scratch {
    hwy::AlignedFreeUniquePtr<double[]> acc;
    size_t num_blocks = 0;
    std::vector<uint8_t> block_mask;
    std::vector<uint32_t> listed, ids;
    std::vector<double> values;
  };
  thread_local Scratch scratch;
  if (scratch.num_blocks < num_blocks_) {
    scratch.acc = hwy::AllocateAligned<double>(size_t{num_blocks_} * kSparseBlock);
    std::fill(scratch.acc.get(), scratch.acc.get() + size_t{num_blocks_} * kSparseBlock, 0.0);
    scratch.block_mask.assign(num_blocks_, 0);
    scratch.num_blocks = num_blocks_;
  }
  const size_t max_listed = std::min<size_t>(num_entries, num_blocks_);
  if (scratch.listed.size() < num_entries + 1) scratch.listed.resize(num_entries + 1);
  if (scratch.ids.size() < (max_listed + 1) * kSparseBlock) {
    scratch.ids.resize((max_listed + 1) * kSparseBlock);
    scratch.values.resize((max_listed + 1) * kSparseBlock);
  }
  const size_t blocks = AccumulateSparseBlocks(ranges, entries_.data(), entry_delta_.get(), scratch.acc.get(),
                                               scratch.block_mask.data(), scratch.listed.data(), 0);
  const size_t n = ListSparseBlocks({scratch.listed.data(), blocks}, constant_of_slot_.get(),
                                    exemplar_of_slot_.data(), common, scratch.acc.get(),
                                    scratch.block_mask.data(), scratch.ids.data(), scratch.values.data());
  out->SetListed(LikelihoodOutput::Form::kSparse, E, {scratch.ids.data(), n}, constant, common);
  std::copy(scratch.values.begin(), scratch.values.begin() + n, out->log_lik.begin());
}

}  // namespace ul::kernels

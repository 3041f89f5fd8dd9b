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
  std::vector<std::vector<uint32_t>> postings(V);
  for (uint32_t q = 0; q < V; ++q) postings[q].reserve(base[q].num_off_base);
  for (uint32_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) {
      if (ex.level(e, q) != base[q].level) postings[q].push_back(e);
    }
  }
  // d_q(l | state) - d_q(l | 0) at the base level: the part common to all exemplars.
  const auto base_delta = [&](uint32_t q, uint8_t state) {
    return double(tables.Row(state, q)[base[q].level]) - double(tables.Row(0, q)[base[q].level]);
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
  std::vector<double> values;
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
    b.first_value = static_cast<uint32_t>(values.size());
    b.entries = AppendEntries(merged, &values);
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
    b.pair = AppendEntries(merged, &values);
  }
  entries_.resize(entries_.size() + kSparseGatherChunk, SparseEntry{0, 0});  // read past the last run by the gather
  // Read past the last entry's deltas: the prefetches (a line past a bundle's start) and the
  // narrower targets' whole-vector loads.
  values.resize(values.size() + kSparseBlock, 0.0);
  if (values.size() > UINT32_MAX) throw std::length_error("sparse_exact: index too large");
  entry_values_ = std::move(values);
}

SparseEntryRange SparseExactIndex::AppendEntries(std::span<const std::pair<uint32_t, double>> corrections,
                                                 std::vector<double>* values) {
  SparseEntryRange range{static_cast<uint32_t>(entries_.size()), 0};
  for (size_t i = 0; i < corrections.size();) {
    const uint32_t block = corrections[i].first / kSparseBlock;
    uint8_t mask = 0;
    const auto first_value = static_cast<uint32_t>(values->size());
    for (; i < corrections.size() && corrections[i].first / kSparseBlock == block; ++i) {
      mask |= uint8_t(1u << corrections[i].first % kSparseBlock);
      // + 0.0: a zero delta is +0.0, so a lane's sum is the unblocked kernel's to the bit.
      values->push_back(corrections[i].second + 0.0);
    }
    entries_.push_back({SparseEntry::Pack(block, mask), first_value});
  }
  range.end = static_cast<uint32_t>(entries_.size());
  return range;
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
  if (ranges.size() < 2 * observed.size()) ranges.resize(2 * observed.size());
  size_t num_ranges = 0;
  double common = 0.0;
  uint64_t terms = observed.size();
  size_t num_entries = 0;
  // The headers asked for all at once (their addresses need no load), before the loop waits on them.
  for (uint32_t q : observed) __builtin_prefetch(&bundles_[q]);
  for (uint32_t q : observed) {
    const Bundle& b = bundles_[q];
    // Branchless: the bundle headers are scattered loads, and a branch on each one's parent bit
    // would hold up the loads of the next ones until it resolved.
    const bool pair = observed_parent(q);
    common += b.common;
    common += pair ? b.pair_common : 0.0;  // + 0.0 is exact: the unblocked kernel's sum
    terms += b.terms + (pair ? b.pair_terms : 0u);
    ranges[num_ranges++] = b.entries;
    ranges[num_ranges] = b.pair;
    num_ranges += pair;
    num_entries += (b.entries.end - b.entries.begin) + (pair ? b.pair.end - b.pair.begin : 0u);
    // The bundle's entries and deltas, scattered over the index, asked for before the loop
    // reaches them (two lines of deltas hold most bundles).
    __builtin_prefetch(entries_.data() + b.entries.begin);
    __builtin_prefetch(entry_values_.data() + b.first_value);
    __builtin_prefetch(entry_values_.data() + b.first_value + 8);
  }
  for (uint32_t q : observed) is_observed[q >> 6] = 0;
  out->terms_evaluated = terms;

  // Block accumulators (+0.0) and touched flags (0) between calls; grown for the largest index.
  struct Scratch {
    hwy::AlignedFreeUniquePtr<double[]> acc;
    size_t num_blocks = 0;
    std::vector<uint8_t> touched;
    std::vector<uint32_t> ids;
    std::vector<double> values;
    std::vector<SparseEntry> flat;
  };
  thread_local Scratch scratch;
  if (scratch.num_blocks < num_blocks_) {
    scratch.acc = hwy::AllocateAligned<double>(size_t{num_blocks_} * kSparseBlock);
    std::fill(scratch.acc.get(), scratch.acc.get() + size_t{num_blocks_} * kSparseBlock, 0.0);
    scratch.touched.assign(SparseTouchedBytes(num_blocks_), 0);
    scratch.num_blocks = num_blocks_;
  }
  const size_t max_listed = (std::min<size_t>(num_entries, num_blocks_) + 1) * kSparseBlock;
  if (scratch.ids.size() < max_listed) {
    scratch.ids.resize(max_listed);
    scratch.values.resize(max_listed);
  }
  if (scratch.flat.size() < num_entries + kSparseGatherChunk) scratch.flat.resize(2 * num_entries + kSparseGatherChunk);
  AccumulateSparseBlocks({ranges.data(), num_ranges}, entries_.data(), entry_values_.data(), scratch.acc.get(),
                         scratch.touched.data(), scratch.flat.data());
  const size_t n = ListSparseBlocks(num_blocks_, scratch.touched.data(), constant_of_slot_.get(),
                                    exemplar_of_slot_.data(), common, scratch.acc.get(), scratch.ids.data(),
                                    scratch.values.data());
  out->SetListed(LikelihoodOutput::Form::kSparse, E, {scratch.ids.data(), n}, constant, common);
  std::copy(scratch.values.begin(), scratch.values.begin() + n, out->log_lik.begin());
}

}  // namespace ul::kernels

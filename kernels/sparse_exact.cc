// kernels/sparse_exact.cc
// Exact sparse evaluation: per-exemplar all-zero constant plus inverted-index corrections over
// the touched words (SPEC section 4; paper eqs. 11-12).
#include "kernels/sparse_exact.h"

#include <algorithm>
#include <bit>

#include "kernels/lockstep_kernels.h"

namespace ul::kernels {

SparseExactIndex::SparseExactIndex(const ExemplarModel& model, const WordTermTables& tables)
    : tables_(tables), num_levels_(model.exemplars.num_levels) {
  const auto& ex = model.exemplars;
  const uint32_t V = ex.num_words, L = ex.num_levels;
  const size_t E = ex.num_exemplars();
  std::vector<uint32_t> counts(size_t{V} * L, 0);
  for (size_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) ++counts[size_t{q} * L + ex.level(e, q)];
  }
  std::vector<uint8_t> base_level(V);  // per word, its most frequent level
  words_.resize(V);
  uint32_t next = 0;
  for (uint32_t q = 0; q < V; ++q) {
    const uint32_t* c = &counts[size_t{q} * L];
    const uint8_t b = static_cast<uint8_t>(std::max_element(c, c + L) - c);
    base_level[q] = b;
    WordEntry& w = words_[q];
    w.posting_begin = next;
    next += static_cast<uint32_t>(E - c[b]);
    w.posting_end = next;
    const uint8_t other = L <= 2 ? 1 - b : b;
    w.base_delta[0] = 0.0;
    for (uint8_t st = 1; st < 4; ++st) {
      w.base_delta[st] = double(tables.Row(st, q)[b]) - double(tables.Row(0, q)[b]);
      // + 0.0: a zero delta is +0.0, never the accumulators' untouched mark -0.0 (Evaluate).
      w.other_delta[st - 1] = Extra(q, st, other) + 0.0;
    }
  }
  posting_exemplar_.resize(next);
  posting_level_.resize(next);
  std::vector<uint32_t> fill(V);
  for (uint32_t q = 0; q < V; ++q) fill[q] = words_[q].posting_begin;
  for (size_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) {
      const uint8_t l = ex.level(e, q);
      if (l != base_level[q]) {
        posting_exemplar_[fill[q]] = static_cast<uint32_t>(e);
        posting_level_[fill[q]++] = l;
      }
    }
  }
  BuildBundles();
}

double SparseExactIndex::Extra(uint32_t q, uint8_t state, uint8_t level) const {
  const float* row = tables_.Row(state, q);
  const float* row0 = tables_.Row(0, q);
  return (double(row[level]) - double(row0[level])) - words_[q].base_delta[state];
}

void SparseExactIndex::BuildBundles() {
  const uint32_t V = tables_.num_words();
  bundles_.resize(V);
  std::vector<std::pair<uint32_t, double>> entries;
  for (uint32_t q = 0; q < V; ++q) {
    Bundle& b = bundles_[q];
    b.parent = tables_.Parent(q);
    // q observed with its parent not (state 2), every child not observed (state 1).
    entries.clear();
    b.common = words_[q].base_delta[2];
    const auto add_word = [&](uint32_t w, uint8_t state) {
      for (uint32_t k = words_[w].posting_begin; k < words_[w].posting_end; ++k) {
        entries.emplace_back(posting_exemplar_[k], Extra(w, state, posting_level_[k]));
      }
    };
    add_word(q, 2);
    for (uint32_t c : tables_.Children(q)) {
      b.common += words_[c].base_delta[1];
      add_word(c, 1);
    }
    // Stable: each exemplar's entries are summed in a fixed order (q, then its children).
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    b.begin = static_cast<uint32_t>(bundle_exemplar_.size());
    for (size_t i = 0; i < entries.size();) {
      const uint32_t e = entries[i].first;
      double sum = 0.0;
      for (; i < entries.size() && entries[i].first == e; ++i) sum += entries[i].second;
      bundle_exemplar_.push_back(e);
      bundle_delta_.push_back(sum + 0.0);  // + 0.0: never the accumulators' untouched mark -0.0
    }
    b.end = static_cast<uint32_t>(bundle_exemplar_.size());
    // q observed with its parent observed too: q at state 3 replaces q at 2 (its own bundle) and
    // q at 1 (its parent's). Two levels: one delta for the whole posting list.
    b.pair_common = words_[q].base_delta[3] - words_[q].base_delta[2] - words_[q].base_delta[1];
    b.pair_other = (words_[q].other_delta[2] - words_[q].other_delta[1] - words_[q].other_delta[0]) + 0.0;
  }
}

namespace {

// An accumulator no correction has reached yet: -0.0, which no sum of corrections can produce
// (x + y is -0.0 only when both are, and every delta is stored as +0.0 when zero), so the first
// touch of an exemplar is told by the very load its accumulation needs.
constexpr uint64_t kUntouchedBits = uint64_t{1} << 63;

}  // namespace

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
  double common = 0.0;
  size_t visits = 0;
  for (uint32_t q : observed) {
    const Bundle& b = bundles_[q];
    common += b.common;
    visits += b.end - b.begin;
    if (observed_parent(q)) {
      common += b.pair_common;
      visits += words_[q].posting_end - words_[q].posting_begin;
    }
  }
  out->terms_evaluated = observed.size() + visits;
  // Corrections summed per exemplar in a scratch of E accumulators, -0.0 between calls.
  thread_local std::vector<double> acc;
  thread_local std::vector<uint32_t> listed;
  if (acc.size() < E) acc.assign(E, -0.0);
  if (listed.size() < visits) listed.resize(visits);
  double* a = acc.data();
  uint32_t* ids = listed.data();
  size_t n = 0;
  const auto visit = [a, ids, &n](uint32_t e, double d) {
    const double before = a[e];
    ids[n] = e;
    n += std::bit_cast<uint64_t>(before) == kUntouchedBits;  // listed once, without a branch
    a[e] = before + d;
  };
  double delta[16];
  for (uint32_t q : observed) {
    const Bundle& b = bundles_[q];
    // The bounds in locals: the listing's stores may alias the bundle (the compiler cannot tell).
    const uint32_t* exemplar = bundle_exemplar_.data() + b.begin;
    const uint32_t* const exemplar_end = bundle_exemplar_.data() + b.end;
    const double* d = bundle_delta_.data() + b.begin;
    for (; exemplar != exemplar_end; ++exemplar, ++d) visit(*exemplar, *d);
    if (!observed_parent(q)) continue;
    // The parent is observed too: q's pair fix over q's own postings.
    const uint32_t* begin = posting_exemplar_.data() + words_[q].posting_begin;
    const uint32_t* end = posting_exemplar_.data() + words_[q].posting_end;
    if (num_levels_ <= 2) {
      for (const uint32_t* e = begin; e != end; ++e) visit(*e, b.pair_other);
    } else {
      for (uint8_t l = 0; l < num_levels_; ++l) delta[l] = (Extra(q, 3, l) - Extra(q, 2, l) - Extra(q, 1, l)) + 0.0;
      const uint8_t* level = posting_level_.data() + words_[q].posting_begin;
      for (const uint32_t* e = begin; e != end; ++e) visit(*e, delta[*level++]);
    }
  }
  for (uint32_t q : observed) is_observed[q >> 6] = 0;
  out->SetListed(LikelihoodOutput::Form::kSparse, E, {ids, n}, constant, common);
  for (size_t j = 0; j < n; ++j) {
    const uint32_t e = ids[j];
    out->log_lik[j] = (constant[e] + common) + a[e];
    a[e] = -0.0;
  }
}

}  // namespace ul::kernels

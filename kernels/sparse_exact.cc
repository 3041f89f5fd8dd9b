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
  base_level_.resize(V);
  words_.resize(V);
  uint32_t next = 0;
  for (uint32_t q = 0; q < V; ++q) {
    const uint32_t* c = &counts[size_t{q} * L];
    const uint8_t b = static_cast<uint8_t>(std::max_element(c, c + L) - c);
    base_level_[q] = b;
    WordEntry& w = words_[q];
    w.posting_begin = next;
    next += static_cast<uint32_t>(E - c[b]);
    w.posting_end = next;
    const uint8_t other = L <= 2 ? 1 - b : b;
    w.base_delta[0] = 0.0;
    for (uint8_t st = 1; st < 4; ++st) {
      const float* row = tables.Row(st, q);
      const float* row0 = tables.Row(0, q);
      w.base_delta[st] = double(row[b]) - double(row0[b]);
      // + 0.0: a zero delta is +0.0, never the accumulators' untouched mark -0.0 (Evaluate).
      w.other_delta[st - 1] = ((double(row[other]) - double(row0[other])) - w.base_delta[st]) + 0.0;
    }
  }
  posting_exemplar_.resize(next);
  posting_level_.resize(next);
  std::vector<uint32_t> fill(V);
  for (uint32_t q = 0; q < V; ++q) fill[q] = words_[q].posting_begin;
  for (size_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) {
      const uint8_t l = ex.level(e, q);
      if (l != base_level_[q]) {
        posting_exemplar_[fill[q]] = static_cast<uint32_t>(e);
        posting_level_[fill[q]++] = l;
      }
    }
  }
}

namespace {

// An accumulator no correction has reached yet: -0.0, which no sum of corrections can produce
// (x + y is -0.0 only when both are, and every delta is stored as +0.0 when zero), so the first
// touch of an exemplar is told by the very load its accumulation needs.
constexpr uint64_t kUntouchedBits = uint64_t{1} << 63;

}  // namespace

void SparseExactIndex::Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const {
  thread_local std::vector<TouchedWord> touched;
  tables_.FindTouched(observed, &touched);
  // Per touched word: the correction at its base level applies to every exemplar (summed into
  // `common`, the output's offset); the postings add the difference of their own level's
  // correction to it.
  const std::span<const double> constant = tables_.ZeroObservationLogLik();
  const uint32_t E = static_cast<uint32_t>(constant.size());
  double common = 0.0;
  size_t postings = 0;
  for (const auto [q, s] : touched) {
    const WordEntry& w = words_[q];
    common += w.base_delta[s];
    postings += w.posting_end - w.posting_begin;
  }
  out->terms_evaluated = touched.size() + postings;
  // Posting visits: (exemplar, delta) for every posting of every touched word.
  double delta[16];
  const auto for_each_posting = [&](auto visit) {
    for (const auto [q, s] : touched) {
      const WordEntry& w = words_[q];
      // The bounds in locals: the visits' stores may alias the entry (the compiler cannot tell).
      const uint32_t* const begin = posting_exemplar_.data() + w.posting_begin;
      const uint32_t* const end = posting_exemplar_.data() + w.posting_end;
      if (num_levels_ <= 2) {
        // Two levels: every posting holds the other level, so one delta serves the whole list.
        const double d = w.other_delta[s - 1];
        for (const uint32_t* e = begin; e != end; ++e) visit(*e, d);
      } else {
        const float* row = tables_.Row(s, q);
        const float* row0 = tables_.Row(0, q);
        for (uint32_t l = 0; l < num_levels_; ++l) {
          delta[l] = ((double(row[l]) - double(row0[l])) - w.base_delta[s]) + 0.0;  // never -0.0
        }
        const uint8_t* level = posting_level_.data() + w.posting_begin;
        for (const uint32_t* e = begin; e != end; ++e) visit(*e, delta[*level++]);
      }
    }
  };
  // Corrections summed per exemplar in a scratch of E accumulators, -0.0 between calls.
  thread_local std::vector<double> acc;
  thread_local std::vector<uint32_t> listed;
  if (acc.size() < E) acc.assign(E, -0.0);
  if (listed.size() < postings) listed.resize(postings);
  double* a = acc.data();
  uint32_t* ids = listed.data();
  size_t n = 0;
  for_each_posting([a, ids, &n](uint32_t e, double d) {
    const double before = a[e];
    ids[n] = e;
    n += std::bit_cast<uint64_t>(before) == kUntouchedBits;  // listed once, without a branch
    a[e] = before + d;
  });
  out->form = LikelihoodOutput::Form::kSparse;
  out->num_exemplars = E;
  out->baseline = constant;
  out->offset = common;
  out->exemplars.assign(ids, ids + n);
  out->log_lik.resize(n);
  for (size_t j = 0; j < n; ++j) {
    const uint32_t e = ids[j];
    out->log_lik[j] = (constant[e] + common) + a[e];
    a[e] = -0.0;
  }
}

}  // namespace ul::kernels

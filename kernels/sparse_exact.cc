// kernels/sparse_exact.cc
// Exact sparse evaluation: per-exemplar all-zero constant plus inverted-index corrections over
// the touched words (SPEC section 4; paper eqs. 11-12).
#include "kernels/sparse_exact.h"

#include <algorithm>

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
      w.other_delta[st - 1] = (double(row[other]) - double(row0[other])) - w.base_delta[st];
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

void SparseExactIndex::Evaluate(std::span<const uint32_t> observed, LikelihoodOutput* out) const {
  thread_local std::vector<TouchedWord> touched;
  tables_.FindTouched(observed, &touched);
  // Per touched word: the correction at its base level applies to every exemplar (summed into
  // `common`); the postings add the difference of their own level's correction to it.
  double common = 0.0;
  for (const auto [q, s] : touched) {
    const WordEntry& w = words_[q];
    common += w.base_delta[s];
  }
  const std::span<const double> constant = tables_.ZeroObservationLogLik();
  const size_t E = constant.size();
  out->log_lik.resize(E);
  double* ll = out->log_lik.data();
  AddToDoubles(constant.data(), common, ll, E);  // full-width SIMD (the baseline is SSE2)
  uint64_t terms = touched.size();
  double delta[16];
  for (const auto [q, s] : touched) {
    const WordEntry& w = words_[q];
    terms += w.posting_end - w.posting_begin;
    if (num_levels_ <= 2) {
      // Two levels: every posting holds the other level, so one delta serves the whole list.
      const double d = w.other_delta[s - 1];
      for (uint32_t k = w.posting_begin; k < w.posting_end; ++k) ll[posting_exemplar_[k]] += d;
    } else {
      const float* row = tables_.Row(s, q);
      const float* row0 = tables_.Row(0, q);
      for (uint32_t l = 0; l < num_levels_; ++l) {
        delta[l] = (double(row[l]) - double(row0[l])) - w.base_delta[s];
      }
      for (uint32_t k = w.posting_begin; k < w.posting_end; ++k) {
        ll[posting_exemplar_[k]] += delta[posting_level_[k]];
      }
    }
  }
  out->terms_evaluated = terms;
}

}  // namespace ul::kernels

// kernels/sparse_exact.cc
// Exact sparse evaluation: per-exemplar all-zero constant plus inverted-index corrections over
// the touched words (SPEC section 4; paper eqs. 11-12).
#include "kernels/sparse_exact.h"

#include <algorithm>

namespace ul::kernels {

SparseExactIndex::SparseExactIndex(const ExemplarModel& model, const WordTermTables& tables)
    : tables_(tables), num_levels_(model.exemplars.num_levels) {
  const auto& ex = model.exemplars;
  const uint32_t V = ex.num_words, L = ex.num_levels;
  const size_t E = ex.num_exemplars();
  std::vector<uint32_t> counts(size_t{V} * L, 0);
  constant_.assign(E, 0.0);
  for (size_t e = 0; e < E; ++e) {
    double sum = 0.0;
    for (uint32_t q = 0; q < V; ++q) {
      const uint8_t l = ex.level(e, q);
      sum += tables.Row(0, q)[l];
      ++counts[size_t{q} * L + l];
    }
    constant_[e] = sum;
  }
  base_level_.resize(V);
  posting_begin_.assign(V + 1, 0);
  for (uint32_t q = 0; q < V; ++q) {
    const uint32_t* c = &counts[size_t{q} * L];
    base_level_[q] = static_cast<uint8_t>(std::max_element(c, c + L) - c);
    posting_begin_[q + 1] = posting_begin_[q] + static_cast<uint32_t>(E - c[base_level_[q]]);
  }
  posting_exemplar_.resize(posting_begin_[V]);
  posting_level_.resize(posting_begin_[V]);
  std::vector<uint32_t> fill(posting_begin_.begin(), posting_begin_.end() - 1);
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
    const uint8_t b = base_level_[q];
    common += double(tables_.Row(s, q)[b]) - double(tables_.Row(0, q)[b]);
  }
  const size_t E = constant_.size();
  out->log_lik.resize(E);
  double* ll = out->log_lik.data();
  for (size_t e = 0; e < E; ++e) ll[e] = constant_[e] + common;
  uint64_t terms = touched.size();
  double delta[16];
  for (const auto [q, s] : touched) {
    const float* row = tables_.Row(s, q);
    const float* row0 = tables_.Row(0, q);
    const uint8_t b = base_level_[q];
    const double base_delta = double(row[b]) - double(row0[b]);
    const uint32_t begin = posting_begin_[q], end = posting_begin_[q + 1];
    terms += end - begin;
    if (num_levels_ <= 2) {
      // Two levels: every posting holds the other level, so one delta serves the whole list.
      const uint32_t other = 1u - b;
      const double d = (double(row[other]) - double(row0[other])) - base_delta;
      for (uint32_t k = begin; k < end; ++k) ll[posting_exemplar_[k]] += d;
    } else {
      for (uint32_t l = 0; l < num_levels_; ++l) delta[l] = (double(row[l]) - double(row0[l])) - base_delta;
      for (uint32_t k = begin; k < end; ++k) ll[posting_exemplar_[k]] += delta[posting_level_[k]];
    }
  }
  out->terms_evaluated = terms;
}

}  // namespace ul::kernels

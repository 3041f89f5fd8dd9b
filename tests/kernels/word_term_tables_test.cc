// Tests kernels/word_term_tables: the four per-state tables reproduce ComputeWordTerms bit for
// bit for any observation (the word term depends only on z_q and z_parent), the all-zero
// constants plus the touched words' corrections give the reference log-likelihood, the packed
// layout holds the model's levels, and the ranked touched words are FindTouched's words in
// the bail-out's order (a comparison sort).
#include "kernels/word_term_tables.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "kernels/random_model.h"

namespace ul::kernels {
namespace {

TEST(WordTermTablesTest, TablesEqualComputeWordTermsAndLayoutsHoldLevels) {
  for (uint32_t levels : {1u, 2u, 7u, 16u}) {
    RandomModelOptions o;
    o.num_words = 203;
    o.num_exemplars = 37;
    o.num_levels = levels;
    o.false_positive = levels == 7 ? 0.02f : 0.0f;
    o.min_words = 5;
    o.max_words = 30;
    const ExemplarModel m = RandomExemplarModel(o);
    ASSERT_EQ(ValidateExemplarModel(m), "");
    const WordTermTables t(m);
    const uint32_t V = o.num_words, L = levels;
    std::vector<float> terms(size_t{V} * L);
    for (uint64_t k = 0; k < 5; ++k) {
      const auto obs = RandomObservation(m, o, k);
      ComputeWordTerms(m, obs, terms.data());
      std::vector<uint8_t> z(V, 0);
      for (uint32_t q : obs) z[q] = 1;
      for (uint32_t q = 0; q < V; ++q) {
        const int32_t p = m.tree.parent[q];
        const float* row = t.Row(WordState(z[q], p >= 0 && z[p]), q);
        for (uint32_t l = 0; l < L; ++l) ASSERT_EQ(row[l], terms[size_t{q} * L + l]) << q << " " << l;
      }
      std::vector<TouchedWord> touched;
      t.FindTouched(obs, &touched);
      for (const auto [q, s] : touched) EXPECT_NE(s, 0) << q;
      // K_e plus the touched words' corrections is the log-likelihood (SPEC section 4).
      std::vector<double> want(o.num_exemplars);
      ExemplarLogLikelihoodsRef(m, obs, want.data());
      for (uint32_t e = 0; e < o.num_exemplars; ++e) {
        double got = t.ZeroObservationLogLik()[e];
        for (const auto [q, s] : touched) got += t.CorrectionRow(s, q)[m.exemplars.level(e, q)];
        EXPECT_NEAR(got, want[e], 1e-5 * std::max(1.0, std::abs(want[e]))) << e;
      }
      // The bail-out's order: 2 Var of the correction at the word's state descending, ties by id.
      std::sort(touched.begin(), touched.end(), [&](const TouchedWord& a, const TouchedWord& b) {
        return std::make_tuple(-t.Var2(a.state, a.word), a.word) < std::make_tuple(-t.Var2(b.state, b.word), b.word);
      });
      std::vector<uint32_t> ranks;
      t.FindTouchedRanks(obs, &ranks);
      ASSERT_EQ(ranks.size(), touched.size());
      for (size_t i = 0; i < ranks.size(); ++i) {
        const WordTermTables::RankedWord& r = t.Ranked(ranks[i]);
        EXPECT_EQ(r.word(), touched[i].word) << i;
        EXPECT_EQ(r.state(), touched[i].state) << i;
        EXPECT_EQ(r.var2, t.Var2(r.state(), r.word()));
        EXPECT_EQ(r.max_abs, t.MaxAbs(r.state(), r.word()));
      }
    }
    // The rank bit sets are left empty: a second call (the all-words observation) is exact too.
    std::vector<uint32_t> all(V), ranks;
    for (uint32_t q = 0; q < V; ++q) all[q] = q;
    t.FindTouchedRanks(all, &ranks);
    EXPECT_EQ(ranks.size(), V);
    EXPECT_TRUE(std::is_sorted(ranks.begin(), ranks.end()));
    std::vector<double> zero(o.num_exemplars);
    ExemplarLogLikelihoodsRef(m, {}, zero.data());
    for (uint32_t e = 0; e < o.num_exemplars; ++e) {
      EXPECT_EQ(t.ZeroObservationLogLik()[e], zero[e]) << e;  // the same double sum
      EXPECT_EQ(t.ZeroObservationTotals()[e], static_cast<float>(zero[e])) << e;
      for (uint32_t q = 0; q < V; ++q) {
        ASSERT_EQ(t.WordMajorLevel(q, e), m.exemplars.level(e, q));
        EXPECT_EQ(t.CorrectionRow(0, q)[m.exemplars.level(e, q)], 0.0f);
      }
    }
  }
}

}  // namespace
}  // namespace ul::kernels

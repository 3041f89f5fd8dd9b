// Tests kernels/base_levels (each word's most frequent level, ties to the lowest) against a
// plain per-word count on random level tables, and on hand-made ties. Integer counts: exact.
#include "kernels/base_levels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace ul::kernels {
namespace {

// Reference: word by word, count each level over the exemplars and keep a strictly larger count
// only, so the lowest of tied levels stays.
std::vector<WordBaseLevel> BaseLevelPerWordRef(const ExemplarSet& ex) {
  std::vector<WordBaseLevel> out(ex.num_words);
  for (uint32_t q = 0; q < ex.num_words; ++q) {
    size_t best_count = 0;
    uint8_t best = 0;
    for (uint32_t l = 0; l < ex.num_levels; ++l) {
      size_t count = 0;
      for (size_t e = 0; e < ex.num_exemplars(); ++e) count += ex.level(e, q) == l;
      if (count > best_count) {
        best_count = count;
        best = static_cast<uint8_t>(l);
      }
    }
    out[q] = {best, static_cast<uint32_t>(ex.num_exemplars() - best_count)};
  }
  return out;
}

ExemplarSet Levels(uint32_t num_words, uint32_t num_levels, std::vector<uint8_t> levels) {
  ExemplarSet ex;
  ex.num_words = num_words;
  ex.num_levels = num_levels;
  ex.exemplar_class.assign(num_words == 0 ? 0 : levels.size() / num_words, 0);
  ex.levels = std::move(levels);
  return ex;
}

void ExpectEqual(const std::vector<WordBaseLevel>& want, const std::vector<WordBaseLevel>& got) {
  ASSERT_EQ(want.size(), got.size());
  for (size_t q = 0; q < want.size(); ++q) {
    EXPECT_EQ(int(want[q].level), int(got[q].level)) << "word " << q;
    EXPECT_EQ(want[q].num_off_base, got[q].num_off_base) << "word " << q;
  }
}

TEST(BaseLevelsTest, TiesGoToTheLowestLevel) {
  // Three exemplars (rows) over four words (columns), four levels.
  const ExemplarSet ex = Levels(4, 4,
                                {0, 1, 3, 2,  //
                                 1, 1, 2, 3,  //
                                 2, 0, 2, 0});
  const std::vector<WordBaseLevel> got = BaseLevelPerWord(ex);
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[0].level, 0);  // 0, 1, 2 once each: the lowest
  EXPECT_EQ(got[0].num_off_base, 2u);
  EXPECT_EQ(got[1].level, 1);  // twice
  EXPECT_EQ(got[1].num_off_base, 1u);
  EXPECT_EQ(got[2].level, 2);  // twice, above the single 3
  EXPECT_EQ(got[2].num_off_base, 1u);
  EXPECT_EQ(got[3].level, 0);  // 2, 3, 0 once each: the lowest, though it comes last
  EXPECT_EQ(got[3].num_off_base, 2u);
}

TEST(BaseLevelsTest, NoExemplarsMeansLevelZeroAndNoPostings) {
  const std::vector<WordBaseLevel> got = BaseLevelPerWord(Levels(3, 2, {}));
  ASSERT_EQ(got.size(), 3u);
  for (const auto& w : got) {
    EXPECT_EQ(w.level, 0);
    EXPECT_EQ(w.num_off_base, 0u);
  }
  EXPECT_TRUE(BaseLevelPerWord(Levels(0, 2, {})).empty());
}

TEST(BaseLevelsTest, MatchesPerWordCountOnRandomLevels) {
  std::mt19937 rng(7);
  for (uint32_t num_levels : {1u, 2u, 3u, 16u}) {
    for (uint32_t num_words : {1u, 5u, 33u}) {
      for (size_t num_exemplars : {1u, 2u, 3u, 8u, 101u}) {
        // Few exemplars over many levels make ties common; a skewed draw makes clear winners.
        for (const bool skewed : {false, true}) {
          SCOPED_TRACE(testing::Message() << "L=" << num_levels << " V=" << num_words << " E=" << num_exemplars
                                          << " skewed=" << skewed);
          std::vector<uint8_t> levels(num_exemplars * num_words);
          std::uniform_int_distribution<uint32_t> any(0, num_levels - 1);
          std::geometric_distribution<uint32_t> low(0.6);
          for (auto& l : levels) l = static_cast<uint8_t>(skewed ? std::min(low(rng), num_levels - 1) : any(rng));
          const ExemplarSet ex = Levels(num_words, num_levels, std::move(levels));
          ExpectEqual(BaseLevelPerWordRef(ex), BaseLevelPerWord(ex));
        }
      }
    }
  }
}

}  // namespace
}  // namespace ul::kernels

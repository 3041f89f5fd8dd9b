// Tests kernels/exemplar_model against eq. (9) worked by hand on a 3-word tree, checks that
// FP = 0 yields finite terms, and that validation finds any level out of range.
#include "kernels/exemplar_model.h"

#include <gtest/gtest.h>

#include <cmath>

namespace ul::kernels {
namespace {

ExemplarModel ThreeWordChain(float fp) {
  ExemplarModel m;
  m.tree.parent = {-1, 0, 1};
  m.tree.p_z1 = {0.3f, 0.2f, 0.4f};
  m.tree.p_z1_given_p0 = {0.3f, 0.1f, 0.3f};
  m.tree.p_z1_given_p1 = {0.3f, 0.6f, 0.5f};
  m.sensor = {0.35f, fp};
  m.exemplars.num_words = 3;
  m.exemplars.num_levels = 2;
  for (int q = 0; q < 3; ++q) {
    m.exemplars.level_pe1.push_back(ExistenceGivenObservation(m.sensor, m.tree.p_z1[q], false));
    m.exemplars.level_pe1.push_back(ExistenceGivenObservation(m.sensor, m.tree.p_z1[q], true));
  }
  m.exemplars.levels = {1, 0, 1};
  m.exemplars.exemplar_class = {0};
  return m;
}

TEST(ExemplarModelTest, Eq9ByHandOnThreeWordTree) {
  const ExemplarModel m = ThreeWordChain(0.05f);
  ASSERT_EQ(ValidateExemplarModel(m), "");
  const std::vector<uint32_t> observed = {0, 1};  // z = (1, 1, 0)
  std::vector<float> t(6);
  ComputeWordTerms(m, observed, t.data());
  // Word 1: s_z = 1, parent z_0 = 1. p(z=1) = 0.2, p(z=1|z_p=1) = 0.6.
  auto eq9 = [](double ps, double pse, double psp) {
    const double a = (1 - ps) * pse * psp, b = ps * (1 - pse) * (1 - psp);
    return a / (a + b);
  };
  const double e1 = eq9(0.2, 0.35, 0.6), e0 = eq9(0.2, 0.05, 0.6);
  const double pe1_lvl0 = m.exemplars.level_pe1[1 * 2 + 0];
  EXPECT_NEAR(t[1 * 2 + 0], std::log(e1 * pe1_lvl0 + e0 * (1 - pe1_lvl0)), 1e-6);
  // Word 2: s_z = 0, parent z_1 = 1: p(z=0) = 0.6, p(z=0|z_p=1) = 0.5, p(z=0|e=1) = 0.65.
  const double f1 = eq9(0.6, 0.65, 0.5), f0 = eq9(0.6, 0.95, 0.5);
  const double pe1_lvl1 = m.exemplars.level_pe1[2 * 2 + 1];
  EXPECT_NEAR(t[2 * 2 + 1], std::log(f1 * pe1_lvl1 + f0 * (1 - pe1_lvl1)), 1e-6);
  // Root: the sensor model alone.
  const double r_pe1 = m.exemplars.level_pe1[0 * 2 + 1];
  EXPECT_NEAR(t[0 * 2 + 1], std::log(0.35 * r_pe1 + 0.05 * (1 - r_pe1)), 1e-6);
  double ll;
  ExemplarLogLikelihoodsRef(m, observed, &ll);
  EXPECT_NEAR(ll, double(t[1]) + double(t[2]) + double(t[5]), 1e-6);
}

// The level check (eight bytes at a time for power-of-two level counts, byte by byte else)
// finds one level too high anywhere: in a whole word, in the tail, for every level count.
TEST(ExemplarModelTest, ValidationFindsAnyLevelOutOfRange) {
  for (uint32_t L = 1; L <= 16; ++L) {
    ExemplarModel m = ThreeWordChain(0.0f);
    m.exemplars.num_levels = L;
    m.exemplars.level_pe1.assign(3 * L, 0.5f);
    m.exemplars.exemplar_class.assign(7, 0);  // 21 levels: two whole 8-byte words and a tail of 5
    // Every level once or more: their OR reaches L for a level count that is no power of two.
    m.exemplars.levels.resize(21);
    for (size_t i = 0; i < 21; ++i) m.exemplars.levels[i] = static_cast<uint8_t>((i * 5) % L);
    ASSERT_EQ(ValidateExemplarModel(m), "") << "L " << L;
    for (float bad : {-0.1f, 1.5f, std::nanf("")}) {
      ExemplarModel broken = m;
      broken.exemplars.level_pe1[3 * L - 1] = bad;
      EXPECT_EQ(ValidateExemplarModel(broken), "a level's existence probability is outside [0, 1]") << bad;
    }
    for (size_t at : {0u, 9u, 15u, 16u, 20u}) {
      for (uint32_t bad : {L, L + 1, 255u}) {
        ExemplarModel broken = m;
        broken.exemplars.levels[at] = static_cast<uint8_t>(bad);
        EXPECT_EQ(ValidateExemplarModel(broken), "an exemplar level is >= num_levels")
            << "L " << L << ", level " << bad << " at " << at;
      }
    }
  }
}

TEST(ExemplarModelTest, ZeroFalsePositiveRateStaysFinite) {
  const ExemplarModel m = ThreeWordChain(0.0f);
  for (const std::vector<uint32_t>& obs :
       {std::vector<uint32_t>{}, {0}, {1}, {2}, {0, 1, 2}}) {
    std::vector<float> t(6);
    ComputeWordTerms(m, obs, t.data());
    for (float v : t) EXPECT_TRUE(std::isfinite(v));
  }
  // pi = 1 in float is re-clamped in double by ComputeWordTerms, so no -inf appears above.
  EXPECT_LE(ExistenceGivenObservation(m.sensor, 0.2f, true), 1.0f);
}

}  // namespace
}  // namespace ul::kernels

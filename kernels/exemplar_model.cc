#include "kernels/exemplar_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <span>

namespace ul::kernels {
namespace {

double Clamp(double p) { return std::clamp(p, kProbClamp, 1.0 - kProbClamp); }

// p(z_q = s_z | e_q = s_e, z_p = s_p) by eq. (9): a / (a + b). `p_s_given_parent` is
// p(z_q = s_z | z_p = s_p), `p_s` the marginal p(z_q = s_z), `p_s_given_e` the sensor model.
double Eq9(double p_s, double p_s_given_e, double p_s_given_parent) {
  p_s = Clamp(p_s);
  p_s_given_e = Clamp(p_s_given_e);
  p_s_given_parent = Clamp(p_s_given_parent);
  const double a = (1.0 - p_s) * p_s_given_e * p_s_given_parent;
  const double b = p_s * (1.0 - p_s_given_e) * (1.0 - p_s_given_parent);
  return Clamp(a / (a + b));
}

// Whether every level is < num_levels. The E x V bytes (22.7 M for the KITTI model, checked on
// every load) are OR-ed eight at a time, which settles it when num_levels is a power of two (the
// OR of bytes < 2^b iff each is), as for every trained model (2 levels); a test per byte took ~9%
// of loading a model. Other level counts compare the bytes one by one.
bool LevelsBelow(std::span<const uint8_t> levels, uint32_t num_levels) {
  if ((num_levels & (num_levels - 1)) != 0) {
    return std::all_of(levels.begin(), levels.end(), [&](uint8_t l) { return l < num_levels; });
  }
  uint64_t any = 0;
  size_t i = 0;
  for (; i + sizeof(uint64_t) <= levels.size(); i += sizeof(uint64_t)) {
    uint64_t word;
    std::memcpy(&word, levels.data() + i, sizeof(word));
    any |= word;
  }
  uint32_t bits = 0;
  for (; i < levels.size(); ++i) bits |= levels[i];
  for (; any != 0; any >>= 8) bits |= static_cast<uint32_t>(any & 0xFF);
  return bits < num_levels;
}

}  // namespace

std::string ValidateExemplarModel(const ExemplarModel& m) {
  const size_t V = m.tree.num_words();
  if (V == 0) return "the vocabulary is empty";
  if (m.tree.p_z1.size() != V || m.tree.p_z1_given_p0.size() != V ||
      m.tree.p_z1_given_p1.size() != V)
    return "tree tables have " + std::to_string(m.tree.p_z1.size()) + "/" +
           std::to_string(m.tree.p_z1_given_p0.size()) + "/" +
           std::to_string(m.tree.p_z1_given_p1.size()) + " entries; expected " + std::to_string(V);
  size_t roots = 0;
  for (size_t q = 0; q < V; ++q) {
    const int32_t p = m.tree.parent[q];
    if (p == -1) {
      ++roots;
    } else if (p < 0 || static_cast<size_t>(p) >= V || static_cast<size_t>(p) == q) {
      return "word " + std::to_string(q) + " has parent " + std::to_string(p);
    }
    for (float v : {m.tree.p_z1[q], m.tree.p_z1_given_p0[q], m.tree.p_z1_given_p1[q]}) {
      if (!(v >= 0.0f && v <= 1.0f)) return "word " + std::to_string(q) + " has a probability outside [0, 1]";
    }
  }
  if (roots != 1) return "the tree has " + std::to_string(roots) + " roots; expected 1";
  if (!(m.sensor.true_positive >= 0 && m.sensor.true_positive <= 1 && m.sensor.false_positive >= 0 &&
        m.sensor.false_positive <= 1))
    return "sensor model probabilities must lie in [0, 1]";
  const auto& e = m.exemplars;
  if (e.num_words != V) return "exemplars have " + std::to_string(e.num_words) + " words; tree has " + std::to_string(V);
  if (e.num_levels < 1 || e.num_levels > 16) return "num_levels " + std::to_string(e.num_levels) + " outside 1..16";
  if (e.level_pe1.size() != size_t{V} * e.num_levels) return "level_pe1 has the wrong size";
  for (const float v : e.level_pe1) {
    if (!(v >= 0.0f && v <= 1.0f)) return "a level's existence probability is outside [0, 1]";
  }
  if (e.levels.size() != e.num_exemplars() * size_t{V}) return "levels has the wrong size";
  if (!LevelsBelow(e.levels, e.num_levels)) return "an exemplar level is >= num_levels";
  return "";
}

float ExistenceGivenObservation(const SensorModel& sensor, float m_q, bool observed) {
  const double m = Clamp(m_q);
  const double p_b_e1 = observed ? sensor.true_positive : 1.0 - sensor.true_positive;
  const double p_b_e0 = observed ? sensor.false_positive : 1.0 - sensor.false_positive;
  const double num = p_b_e1 * m;
  const double den = num + p_b_e0 * (1.0 - m);
  return static_cast<float>(Clamp(den > 0 ? num / den : m));
}

void ComputeWordTerms(const ExemplarModel& model, std::span<const uint32_t> observed, float* out) {
  const auto& tree = model.tree;
  const size_t V = tree.num_words();
  const uint32_t L = model.exemplars.num_levels;
  std::vector<uint8_t> z(V, 0);
  for (uint32_t q : observed) z[q] = 1;
  const double tp = model.sensor.true_positive;
  const double fp = model.sensor.false_positive;
  for (size_t q = 0; q < V; ++q) {
    const bool s = z[q] != 0;
    // p(z_q = s | e_q = 1) and p(z_q = s | e_q = 0): the sensor model.
    const double p_s_e1 = s ? tp : 1.0 - tp;
    const double p_s_e0 = s ? fp : 1.0 - fp;
    double given_e1, given_e0;
    const int32_t parent = tree.parent[q];
    if (parent < 0) {
      given_e1 = Clamp(p_s_e1);
      given_e0 = Clamp(p_s_e0);
    } else {
      const double p1 = tree.p_z1[q];
      const double p_s = s ? p1 : 1.0 - p1;
      const double c1 = z[parent] ? tree.p_z1_given_p1[q] : tree.p_z1_given_p0[q];
      const double p_s_given_parent = s ? c1 : 1.0 - c1;
      given_e1 = Eq9(p_s, p_s_e1, p_s_given_parent);
      given_e0 = Eq9(p_s, p_s_e0, p_s_given_parent);
    }
    for (uint32_t l = 0; l < L; ++l) {
      const double pe1 = Clamp(model.exemplars.level_pe1[q * L + l]);
      // Eq. (8): marginalise the existence variable.
      out[q * L + l] = static_cast<float>(std::log(given_e1 * pe1 + given_e0 * (1.0 - pe1)));
    }
  }
}

void ExemplarLogLikelihoodsRef(const ExemplarModel& model, std::span<const uint32_t> observed,
                               double* out) {
  const auto& ex = model.exemplars;
  const size_t V = ex.num_words;
  const uint32_t L = ex.num_levels;
  std::vector<float> terms(V * L);
  ComputeWordTerms(model, observed, terms.data());
  for (size_t i = 0; i < ex.num_exemplars(); ++i) {
    double sum = 0.0;
    const uint8_t* lv = &ex.levels[i * V];
    for (size_t q = 0; q < V; ++q) sum += terms[q * L + lv[q]];
    out[i] = sum;
  }
}

}  // namespace ul::kernels

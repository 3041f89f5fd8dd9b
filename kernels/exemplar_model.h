// kernels/exemplar_model.h
// What the likelihood kernels evaluate, independent of how it was learned: the Chow-Liu tree's
// tables, the sensor model and the exemplars' existence levels (SPEC section 3, paper eqs. 6-12),
// plus the per-observation word terms d_q(level) that every kernel sums.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ul::kernels {

/// Chow-Liu tree over the vocabulary (paper Sect. 5.4). All probabilities in (0, 1).
struct ChowLiuTables {
  std::vector<int32_t> parent;       ///< parent word of q; -1 for the root (exactly one root)
  std::vector<float> p_z1;           ///< marginal p(z_q = 1)
  std::vector<float> p_z1_given_p0;  ///< p(z_q = 1 | z_parent = 0); unused for the root
  std::vector<float> p_z1_given_p1;  ///< p(z_q = 1 | z_parent = 1); unused for the root
  size_t num_words() const { return parent.size(); }
};

/// Detector model (paper eq. 2; SPEC: the paper's "p(z=0|e=1) = 0" is a typo for FP = 0).
struct SensorModel {
  float true_positive = 0.35f;   ///< p(z = 1 | e = 1)
  float false_positive = 0.0f;   ///< p(z = 1 | e = 0); 0 is allowed (clamped before logs)
};

/// Exemplars as existence levels: exemplar i has level levels[i * V + q] for word q, and that
/// level means p(e_q = 1 | C_i) = level_pe1[q * L + level]. Single-observation exemplars use two
/// levels (0: the word was absent from the training patch, 1: present); online updates add more.
struct ExemplarSet {
  uint32_t num_words = 0;             ///< V
  uint32_t num_levels = 2;            ///< L, 1..16
  std::vector<float> level_pe1;       ///< V x L, word-major
  std::vector<uint8_t> levels;        ///< E x V, exemplar-major (reference layout)
  std::vector<uint16_t> exemplar_class;  ///< class index of each exemplar
  size_t num_exemplars() const { return exemplar_class.size(); }
  uint8_t level(size_t exemplar, size_t word) const { return levels[exemplar * num_words + word]; }
};

struct ExemplarModel {
  ChowLiuTables tree;
  SensorModel sensor;
  ExemplarSet exemplars;
};

/// Every probability is clamped into [kProbClamp, 1 - kProbClamp] before a logarithm (SPEC 3).
inline constexpr double kProbClamp = 1e-9;

/// Empty string when the model is consistent, else what is wrong (sizes, ranges, tree shape).
std::string ValidateExemplarModel(const ExemplarModel& model);

/// p(e_q = 1 | observed z_q = b) by eq. (10) with the per-word approximation and prior
/// m_q = p(z_q = 1) (SPEC section 3); clamped into [kProbClamp, 1 - kProbClamp].
float ExistenceGivenObservation(const SensorModel& sensor, float m_q, bool observed);

/// Per-observation word terms: out[q * L + l] = d_q for an exemplar at level l of word q, i.e.
/// ln sum_{s_e} p(z_q | e_q = s_e, z_parent) p(e_q = s_e | level l)   (eqs. 8-9, 12),
/// the root using the sensor model alone (it has no parent term). `observed` lists the words
/// with z_q = 1, sorted ascending, no duplicates. `out` has V * L entries.
void ComputeWordTerms(const ExemplarModel& model, std::span<const uint32_t> observed, float* out);

/// Reference (scalar_full): ln p(z | C_i) = sum_q d_q^i for every exemplar, summed in double in
/// word order (eq. 11). `out` has E entries. The fast kernels are tested against this.
void ExemplarLogLikelihoodsRef(const ExemplarModel& model, std::span<const uint32_t> observed,
                               double* out);

}  // namespace ul::kernels

// engine/mrf/potentials.h
// The learned potentials of paper Sect. 6.2: unary 1 - p(C^k|z) (eq. 20), spatial 1 - phi_ij
// from label co-occurrence counts (eqs. 21-22), temporal Potts (the intent of eqs. 23-24, which
// the paper prints the wrong way round; SPEC section 5), weighted by lambda_s and lambda_t.
#pragma once

#include <span>
#include <vector>

#include "engine/status.h"

namespace ul::mrf {

/// theta_s(k) = 1 - p_k (eq. 20). kInvalidArgument when a p_k is not in [0, 1] or finite, or the
/// sum is off 1 by more than 1e-3 (names the index and the value).
Result<std::vector<float>> UnaryFromPosterior(std::span<const float> posterior);

/// Label co-occurrence over the spatial edges of labelled training scenes: L_ij = number of
/// edges joining a node of class i and one of class j (symmetric; an edge of two class-i nodes
/// counts once in L_ii). L_i = sum_j L_ij is then the number of edges touching class i, and
/// phi_ij = L_ij / (L_i + L_j - L_ij) is the share of edges touching i or j that join i and j.
class LabelCooccurrence {
 public:
  explicit LabelCooccurrence(int num_classes);
  /// From a K x K symmetric matrix of counts (>= 0, finite); kInvalidArgument otherwise.
  static Result<LabelCooccurrence> FromCounts(int num_classes, std::span<const double> counts);

  int num_classes() const { return k_; }
  /// Counts one edge between classes a and b (order irrelevant); UL_CHECK on range.
  void AddEdge(int a, int b);
  double count(int a, int b) const { return counts_[size_t(a) * k_ + b]; }
  /// sum_j L_ij.
  double edges_touching(int a) const;
  /// Eq. (22); 0 where no training edge touches i or j.
  double Phi(int a, int b) const;

 private:
  int k_;
  std::vector<double> counts_;
};

/// lambda_s * (1 - phi_ij) as a K x K row-major matrix (eq. 21). kInvalidArgument if lambda_s
/// is negative or not finite.
Result<std::vector<float>> SpatialCostMatrix(const LabelCooccurrence& cooccurrence,
                                             float lambda_s = 1.0f);

/// lambda_t * [i != j] as a K x K matrix. kInvalidArgument as above.
Result<std::vector<float>> TemporalPottsMatrix(int num_classes, float lambda_t = 1.0f);

}  // namespace ul::mrf

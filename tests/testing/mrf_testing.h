// tests/testing/mrf_testing.h
// Helpers of the MRF tests: random patch posteriors, random patch-weighted two-frame windows, and
// the check of a built model against a reference energy written from the definition over every
// labelling (and, on trees, of brute force and TRW-S against its minimum).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <span>
#include <vector>

#include "engine/mrf/brute_force.h"
#include "engine/mrf/pairwise_model.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/trws.h"

namespace ul::testing {

/// One distribution over K classes per patch, every entry in [0.01, 1) before normalising (so
/// no unary is exactly 0 or 1).
inline std::vector<float> RandomPosteriors(int patches, int K, std::mt19937* rng) {
  std::uniform_real_distribution<float> u(0.01f, 1.0f);
  std::vector<float> p(size_t(patches) * K);
  for (int i = 0; i < patches; ++i) {
    float sum = 0;
    for (int k = 0; k < K; ++k) sum += p[size_t(i) * K + k] = u(*rng);
    for (int k = 0; k < K; ++k) p[size_t(i) * K + k] /= sum;
  }
  return p;
}

/// Expects model.Energy(x) == reference(x) within 1e-5 for every labelling x of the model's
/// nodes (stops at the first mismatch) and returns the least reference energy.
template <typename Reference>
double CheckEnergiesAndMinimise(const mrf::PairwiseModel& model, const Reference& reference) {
  const int n = model.num_nodes(), K = model.num_labels();
  size_t labellings = 1;
  for (int i = 0; i < n; ++i) labellings *= size_t(K);
  std::vector<int> x(size_t(n), 0);
  double best = 1e30;
  for (size_t code = 0; code < labellings; ++code) {
    size_t c = code;
    for (int i = 0; i < n; ++i, c /= size_t(K)) x[size_t(i)] = int(c % size_t(K));
    const double e = reference(x);
    if (std::abs(model.Energy(x) - e) > 1e-5) {
      ADD_FAILURE() << "labelling " << code << ": model " << model.Energy(x) << ", reference " << e;
      return best;
    }
    best = std::min(best, e);
  }
  return best;
}

/// The random parts of a two-frame window with patch weights: posteriors of n0 + n1 patches over
/// K classes, weights of one weighting from random point counts (1..400) and spatial counts.
struct RandomWeightedWindow {
  int K = 3, n0 = 0, n1 = 0;
  std::vector<float> p0, p1;
  std::vector<float> w;  ///< n0 + n1 patch weights, frame 0's first
  mrf::LabelCooccurrence co{1};

  std::span<const float> w0() const { return std::span<const float>(w).first(size_t(n0)); }
  std::span<const float> w1() const { return std::span<const float>(w).subspan(size_t(n0)); }
  /// min(w_u, w_v) rounded to a power of 2^(1/4), for window nodes u and v (frame 1's after
  /// frame 0's): the scale of an edge between them (potentials.h, PairScaleLevel).
  double PairScale(int u, int v) const {
    const double m = std::min(w[size_t(u)], w[size_t(v)]);
    return std::exp2(std::round(std::log2(m) * 4.0) / 4.0);
  }
  /// Eq. (20) times w_p, summed over both frames, for a labelling of the window's nodes.
  double UnaryEnergy(const std::vector<int>& x) const {
    double e = 0;
    for (int i = 0; i < n0; ++i) e += w[size_t(i)] * (1.0 - p0[size_t(i) * K + x[size_t(i)]]);
    for (int i = 0; i < n1; ++i) {
      e += w[size_t(n0 + i)] * (1.0 - p1[size_t(i) * K + x[size_t(n0 + i)]]);
    }
    return e;
  }
};

inline RandomWeightedWindow MakeRandomWeightedWindow(mrf::PatchWeight weighting, int K, int n0,
                                                     int n1, std::mt19937* rng) {
  RandomWeightedWindow r;
  r.K = K;
  r.n0 = n0;
  r.n1 = n1;
  r.p0 = RandomPosteriors(n0, K, rng);
  r.p1 = RandomPosteriors(n1, K, rng);
  std::vector<size_t> points(size_t(n0 + n1));
  for (size_t& n : points) n = 1 + (*rng)() % 400;
  r.w = mrf::PatchWeights(weighting, points);
  r.co = mrf::LabelCooccurrence(K);
  for (int k = 0; k < 20; ++k) r.co.AddEdge(int((*rng)() % K), int((*rng)() % K));
  return r;
}

/// For a tree-shaped model: CheckEnergiesAndMinimise, and brute force and TRW-S (exact on
/// trees, 50 iterations) both reach that minimum, TRW-S's bound not above it.
template <typename Reference>
void ExpectTreeSolvedExactly(const mrf::PairwiseModel& model, const Reference& reference) {
  const double best = CheckEnergiesAndMinimise(model, reference);
  EXPECT_NEAR(mrf::SolveBruteForce(model).value().energy, best, 1e-5);
  mrf::TrwsOptions options;
  options.max_iterations = 50;
  const mrf::SolveResult trws = mrf::SolveTrws(model, options).value();
  EXPECT_NEAR(trws.energy, best, 1e-4);
  EXPECT_LE(trws.lower_bound, best + 1e-4);
}

}  // namespace ul::testing

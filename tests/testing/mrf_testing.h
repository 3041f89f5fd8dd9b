// tests/testing/mrf_testing.h
// Helpers of the MRF tests: random patch posteriors, and the check of a built model against a
// reference energy written from the definition over every labelling.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "engine/mrf/pairwise_model.h"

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

}  // namespace ul::testing

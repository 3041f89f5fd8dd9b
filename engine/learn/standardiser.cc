// engine/learn/standardiser.cc
// Per-dimension standardisation of the point features (SPEC section 2, step 4).
#include "engine/learn/standardiser.h"

#include <cmath>
#include <string>

namespace ul::learn {

void Standardiser::Apply(float* x, size_t n) const {
  const size_t d = dim();
  for (size_t i = 0; i < n; ++i) {
    float* row = x + i * d;
    for (size_t j = 0; j < d; ++j) row[j] = (row[j] - mean[j]) * inv_std[j];
  }
}

Result<Standardiser> FitStandardiser(const float* x, size_t n, size_t dim) {
  if (n == 0 || dim == 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "FitStandardiser: need at least one vector of at least one dimension; got n=" +
                      std::to_string(n) + ", dim=" + std::to_string(dim));
  }
  std::vector<double> sum(dim, 0.0);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < dim; ++j) {
      const float v = x[i * dim + j];
      if (!std::isfinite(v)) {
        return Status(ErrorCode::kInvalidArgument, "FitStandardiser: feature row " + std::to_string(i) +
                                                       ", dimension " + std::to_string(j) +
                                                       " is not finite");
      }
      sum[j] += v;
    }
  }
  Standardiser s;
  s.mean.resize(dim);
  s.inv_std.resize(dim);
  std::vector<double> sq(dim, 0.0);
  for (size_t j = 0; j < dim; ++j) sum[j] /= static_cast<double>(n);
  // Second pass about the mean: no catastrophic cancellation for features with a large offset.
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < dim; ++j) {
      const double dv = x[i * dim + j] - sum[j];
      sq[j] += dv * dv;
    }
  }
  for (size_t j = 0; j < dim; ++j) {
    const double sd = std::sqrt(sq[j] / static_cast<double>(n));
    s.mean[j] = static_cast<float>(sum[j]);
    s.inv_std[j] = sd > 1e-12 ? static_cast<float>(1.0 / sd) : 1.0f;
  }
  return s;
}

}  // namespace ul::learn

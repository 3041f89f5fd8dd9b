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
  const std::span<const float> whole(x, n * dim);
  return FitStandardiser(std::span<const std::span<const float>>(&whole, 1), dim);
}

Result<Standardiser> FitStandardiser(std::span<const std::span<const float>> parts, size_t dim) {
  size_t n = 0;
  for (const std::span<const float> part : parts) {
    if (dim != 0 && part.size() % dim != 0) {
      return Status(ErrorCode::kInvalidArgument, "FitStandardiser: a part of " + std::to_string(part.size()) +
                                                     " values after row " + std::to_string(n) +
                                                     " is not a whole number of rows of dimension " +
                                                     std::to_string(dim));
    }
    if (dim != 0) n += part.size() / dim;
  }
  if (n == 0 || dim == 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "FitStandardiser: need at least one vector of at least one dimension; got n=" +
                      std::to_string(n) + ", dim=" + std::to_string(dim));
  }
  // Both passes visit the rows part after part, each part's in order: the sums of one array.
  std::vector<double> sum(dim, 0.0);
  size_t row_base = 0;
  for (const std::span<const float> part : parts) {
    const size_t rows = part.size() / dim;
    for (size_t i = 0; i < rows; ++i) {
      for (size_t j = 0; j < dim; ++j) {
        const float v = part[i * dim + j];
        if (!std::isfinite(v)) {
          return Status(ErrorCode::kInvalidArgument, "FitStandardiser: feature row " + std::to_string(row_base + i) +
                                                         ", dimension " + std::to_string(j) + " is not finite");
        }
        sum[j] += v;
      }
    }
    row_base += rows;
  }
  Standardiser s;
  s.mean.resize(dim);
  s.inv_std.resize(dim);
  std::vector<double> sq(dim, 0.0);
  for (size_t j = 0; j < dim; ++j) sum[j] /= static_cast<double>(n);
  // Second pass about the mean: no catastrophic cancellation for features with a large offset.
  for (const std::span<const float> part : parts) {
    const size_t rows = part.size() / dim;
    for (size_t i = 0; i < rows; ++i) {
      for (size_t j = 0; j < dim; ++j) {
        const double dv = part[i * dim + j] - sum[j];
        sq[j] += dv * dv;
      }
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

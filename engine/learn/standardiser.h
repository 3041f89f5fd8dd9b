// engine/learn/standardiser.h
// Per-dimension standardisation of the 35-d point features (SPEC section 2, step 4): mean and
// standard deviation from the training set, applied before clustering and quantisation.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "engine/status.h"

namespace ul::learn {

/// x' = (x - mean) * inv_std per dimension. Dimensions with (near) zero spread get inv_std = 1,
/// so a constant feature maps to 0 instead of dividing by zero.
struct Standardiser {
  std::vector<float> mean;     ///< per dimension
  std::vector<float> inv_std;  ///< per dimension, > 0
  size_t dim() const { return mean.size(); }

  /// Standardises `n` row-major vectors of dim() floats in place. Thread-safe (const).
  void Apply(float* x, size_t n) const;
};

/// Mean and standard deviation over `n` row-major vectors of `dim` floats (two passes in double).
/// kInvalidArgument when n == 0, dim == 0 or a value is not finite (the message names the row).
Result<Standardiser> FitStandardiser(const float* x, size_t n, size_t dim);

/// The same over the rows of several arrays taken one after another (each training frame's own
/// features), without concatenating them: the same sums in the same order, so the standardiser
/// of their concatenation to the bit. Empty parts are allowed; kInvalidArgument also for a part
/// whose size is not a multiple of `dim` (rows are then numbered across the parts).
Result<Standardiser> FitStandardiser(std::span<const std::span<const float>> parts, size_t dim);

}  // namespace ul::learn

// kernels/bailout_bounds.cc
// Bennett / Hoeffding catch-up thresholds for the bail-out (paper eq. 15 as corrected in
// SPEC section 4).
#include "kernels/bailout_bounds.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace ul::kernels {
namespace {

// -ln of the Bennett bound at Delta: (Delta/M) f - (sigma^2/M^2)(cosh f - 1) with
// f = asinh(x), x = Delta M / sigma^2, using cosh(asinh x) = sqrt(1 + x^2) and
// sqrt(1 + x^2) - 1 = x^2 / (sqrt(1 + x^2) + 1) so that neither overflow nor cancellation
// occurs for any x. The caller passes f, which its Newton step needs too (one asinh a step).
double BennettExponent(double delta, double var, double m, double x, double f) {
  const double root = std::sqrt(1.0 + x * x);
  return delta * f / m - (var / (m * m)) * (x * x / (root + 1.0));
}

}  // namespace

double CatchUpDelta(const RemainingWordStats& s, double epsilon, bool hoeffding) {
  return CatchUpDeltaForLog(s, -std::log(epsilon), hoeffding);
}

double CatchUpDeltaForLog(const RemainingWordStats& s, double log_inv_eps, bool hoeffding) {
  if (s.sum_abs <= 0 || s.max_abs <= 0) return 0.0;
  double delta;
  if (hoeffding || s.var_sum <= 0) {
    delta = std::sqrt(2.0 * s.sum_sq * log_inv_eps);
  } else {
    const double var = s.var_sum, m = s.max_abs;
    // The exponent is increasing and convex in Delta with derivative f/M, and below the
    // Gaussian exponent Delta^2 / (2 sigma^2): Newton from the Gaussian root converges from above.
    delta = std::sqrt(2.0 * var * log_inv_eps);
    for (int it = 0; it < 50; ++it) {
      const double x = delta * m / var;
      const double f = std::asinh(x);
      const double step = (log_inv_eps - BennettExponent(delta, var, m, x, f)) * m / f;
      delta += step;
      if (std::abs(step) <= 1e-9 * delta) break;
    }
  }
  return std::min(delta, s.sum_abs);
}

double ClassPosteriorMargin(std::span<const uint16_t> exemplar_class, double tolerance) {
  if (tolerance <= 0 || exemplar_class.empty()) return 0.0;
  std::vector<size_t> size;
  for (uint16_t k : exemplar_class) {
    if (k >= size.size()) size.resize(k + 1u, 0);
    ++size[k];
  }
  const auto nonempty = [](size_t n) { return n > 0; };
  const double classes = double(std::count_if(size.begin(), size.end(), nonempty));
  const double largest = double(*std::max_element(size.begin(), size.end()));
  return std::max(0.0, std::log(classes * largest / tolerance));
}

}  // namespace ul::kernels

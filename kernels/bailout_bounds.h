// kernels/bailout_bounds.h
// The bail-out thresholds Delta*_t (paper Sect. 5.6, eqs. 14-18; SPEC section 4): how far an
// exemplar may trail the best before the remaining words can no longer make it catch up,
// except with probability epsilon, from Bennett's (or Hoeffding's) inequality.
#pragma once

#include <cstdint>
#include <span>

namespace ul::kernels {

/// Statistics of the words that remain to be evaluated, over which S = sum_q X_q ranges
/// (X_q: the difference word q makes between two exemplars).
struct RemainingWordStats {
  double var_sum = 0;  ///< sigma^2 = sum_q E[X_q^2] (= 2 Var of the word term over exemplars)
  double max_abs = 0;  ///< M = max_q |X_q| (the spread of the word's term over its used levels)
  double sum_abs = 0;  ///< sum_q max |X_q|: S can never exceed it
  double sum_sq = 0;   ///< sum_q (max |X_q|)^2, for Hoeffding
};

/// Delta* with P(S > Delta*) <= epsilon, epsilon in (0, 1):
/// Bennett: exp((sigma^2/M^2)(cosh f - 1) - (Delta/M) f) = epsilon, f = asinh(Delta M / sigma^2),
/// solved by Newton from the Gaussian value sqrt(2 sigma^2 ln(1/eps)), which lies below the
/// root; the iterates after the first lie above it, so the returned value errs on the safe
/// (larger) side. Hoeffding: sqrt(2 sum_sq ln(1/eps)). Either is capped by sum_abs, the
/// deterministic bound; 0 when nothing can change. Deterministic (pure function of its inputs).
double CatchUpDelta(const RemainingWordStats& stats, double epsilon, bool hoeffding);
/// The same with ln(1 / epsilon) given (solved per block and observation: no logarithm each).
double CatchUpDeltaForLog(const RemainingWordStats& stats, double log_inv_epsilon, bool hoeffding);

/// The class-aware margin ln(K n_max / tolerance) (0 when tolerance is 0), K the number of
/// classes with exemplars and n_max the size of the largest. Why it suffices (paper eqs. 1, 4):
/// with class priors pi_k, the unnormalised posterior of class k is u_k = (pi_k / n_k) sum_{i in
/// k} L_i. If every discarded exemplar ends at least m nats below the best exemplar b (of class
/// c, likelihood L_b), discarding them lowers u_k by at most pi_k L_b e^-m, while the normaliser
/// is at least u_c >= (pi_c / n_c) L_b; so every posterior moves by at most e^-m n_c / pi_c,
/// which is K n_c <= K n_max for uniform priors and E <= K n_max for priors proportional to
/// the class sizes. m = ln(K n_max / tolerance) makes that at most `tolerance`.
double ClassPosteriorMargin(std::span<const uint16_t> exemplar_class, double tolerance);

}  // namespace ul::kernels

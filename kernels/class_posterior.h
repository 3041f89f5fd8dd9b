// kernels/class_posterior.h
// The sums of the class posterior (SPEC section 3; paper eqs. 1 and 4): per class, the sum over
// its exemplars of exp(ln p(z | C_i) - shift), with a Highway SIMD exp (hwy/contrib/math) over
// the exemplar log-likelihoods instead of one libm exp per exemplar.
//
// Cost model per observation of E exemplars and K classes: one pass for the maximum (a load and
// a max per vector) and one for the sums (per vector: ~30 vector operations of exp, two
// widenings of the 16-bit class ids and, per class, a compare, a select and an add). With
// K <= 8 one pass holds every class's accumulator in registers; more classes take one pass per
// group of 8 (each recomputing the exps). KITTI (E = 4,691, K = 5, AVX-512): ~4.7 k vector
// operations, against 4,691 scalar libm calls (~2.8 ns each).
#pragma once

#include <cstddef>
#include <cstdint>

namespace ul::kernels {

/// Largest of x[0..n); -infinity when n == 0. The inputs hold no NaN.
double MaxOfDoubles(const double* x, size_t n);
/// Scalar reference of MaxOfDoubles.
double MaxOfDoublesRef(const double* x, size_t n);

/// sums[k] = sum over i < n with cls[i] == k of exp(log_lik[i] - shift), for k < num_classes
/// (every cls[i] < num_classes). `shift` is finite and >= every log_lik[i], which may be
/// -infinity (adds 0). Each exp is within 1 ulp of std::exp (Highway's Exp; results below the
/// normal range may flush to 0), and lanes sum in another order than the reference: each sum is
/// within (n + 2) * eps relative of ClassExpSumsRef's, plus n * DBL_MIN absolute.
void ClassExpSums(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                  double* sums);
/// Scalar reference: std::exp per exemplar, summed in index order.
void ClassExpSumsRef(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                     double* sums);

}  // namespace ul::kernels

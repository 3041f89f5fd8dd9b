// kernels/class_posterior.h
// The sums of the class posterior (SPEC section 3; paper eqs. 1 and 4): per class, the sum over
// its exemplars of exp(ln p(z | C_i) - shift), with a Highway SIMD exp (hwy/contrib/math) over
// the exemplar log-likelihoods instead of one libm exp per exemplar; for the listed output forms
// (kernels/likelihood_evaluator.h) straight from the kernel's list of exemplar ids.
//
// Cost model per observation of n exemplars and K classes, one vector of N lanes at a time: one
// pass for the sums (per vector: ~25 vector operations of exp, the lanes' classes, one max for
// the overall maximum and, per class, a compare and a masked add; the caller's shift is sampled,
// kernels/class_log_sums.h, so no maximum pass comes first). Dense form: the classes are the
// 16-bit ids, loaded and widened (one conversion). Listed form (n listed ids): two gathers from
// one interleaved per-exemplar table (weight, class), which share a cache line per exemplar, and
// one fused multiply-add taking the listed exemplars' weights off their exps in the same
// accumulators; nothing is copied first; optionally each class's peak (one masked max per class).
// With K <= 8 one pass holds every class's accumulators in registers; more classes take one pass
// per group of 8 (each recomputing the exps). The own-peak passes (rare: a class > ~460 nats
// below the others): ClassPeaks, a compare and a masked max per class and vector, then
// ClassExpSumsAboutShifts, the sums' pass plus one select per class. KITTI (E = 4,693, K = 5,
// AVX-512): ~590 vectors of ~40 operations, ~5 us a patch from memory on the shared 2-vCPU
// machine (~1 ns an exemplar; 4,693 libm exps would take ~13 us). Listed, per vector of 8:
// ~12 ns (random model, 7 classes, ~300 listed: ~0.5 us of the 0.61 us posterior).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace ul::kernels {

/// Largest of x[0..n); -infinity when n == 0. The inputs hold no NaN. Four chains of maxima (one
/// would wait out Max's latency every vector).
double MaxOfDoubles(const double* x, size_t n);
/// Scalar reference of MaxOfDoubles.
double MaxOfDoublesRef(const double* x, size_t n);

/// sums[k] = sum over i < n with cls[i] == k of exp(log_lik[i] - shift), for k < num_classes
/// (every cls[i] < num_classes); returns the largest log_lik[i] (-infinity when n == 0), found
/// in the same pass (one max per vector), so that a caller may pass an estimate of it as
/// `shift` and check it after one pass over the values instead of two. `shift` is finite;
/// log_lik[i] may be -infinity (adds 0) and may exceed shift, up to ~700 (e^709 overflows: past
/// that the sums are meaningless, which the returned maximum tells). Each exp is within 1 ulp
/// of std::exp (Highway's Exp; results below the normal range may flush to 0), and lanes sum in
/// another order than the reference: each sum is within (n + 2) * eps relative of
/// ClassExpSumsRef's, plus n * DBL_MIN absolute.
double ClassExpSums(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                    double* sums);
/// Scalar reference: std::exp per exemplar, summed in index order.
double ClassExpSumsRef(const double* log_lik, const uint16_t* cls, size_t n, double shift, size_t num_classes,
                       double* sums);

/// ClassExpSums with a shift per class: sums[k] = sum over i with cls[i] == k of
/// exp(log_lik[i] - shifts[k]); every shifts[k] finite and >= the values of class k (the own-peak
/// sums of a class far below the others). The same precision as ClassExpSums' against
/// ClassExpSumsAboutShiftsRef. Per vector: ClassExpSums' operations and one select per class.
void ClassExpSumsAboutShifts(const double* log_lik, const uint16_t* cls, size_t n, const double* shifts,
                             size_t num_classes, double* sums);
/// Scalar reference: std::exp per exemplar, summed in index order.
void ClassExpSumsAboutShiftsRef(const double* log_lik, const uint16_t* cls, size_t n, const double* shifts,
                                size_t num_classes, double* sums);

/// peaks[k] = the largest log_lik[i] with cls[i] == k (-infinity when none), k < num_classes,
/// exactly. Per vector one compare and one masked max per class.
void ClassPeaks(const double* log_lik, const uint16_t* cls, size_t n, size_t num_classes, double* peaks);
/// Scalar reference of ClassPeaks.
void ClassPeaksRef(const double* log_lik, const uint16_t* cls, size_t n, size_t num_classes, double* peaks);

/// The per-exemplar table of the listed forms' sums: exemplar i's weight at [2i] and its class
/// (exactly, as a double) at [2i + 1], so that a listed exemplar's two look-ups share a cache
/// line; then one padding entry (weight 0, class -1, no class's), which the SIMD lanes past the
/// list's end read. `weight` empty: all weights 0. Every cls[i] < 2^16 fits a double exactly.
std::vector<double> ExemplarWeightClassTable(std::span<const uint16_t> cls, std::span<const double> weight);

/// The listed forms' sums: for j < n, listed exemplar ids[j] (< E, the table's exemplars) has
/// log-likelihood log_lik[j], class k(j) and weight w(j) in `table` (ExemplarWeightClassTable,
/// every class < num_classes); sums[k] = sum over j with k(j) == k of
/// exp(log_lik[j] - shift) - weight_scale * w(j) (kernels/class_log_sums.h: a class's listed
/// mass less their share of its baseline mass; weight_scale 0: no weights read). Each term is
/// rounded once after its exp (a fused multiply-add; the exp within 1 ulp of std::exp); lanes
/// sum in another order than the reference: each sum is within (n + 2) * eps times the sum of
/// its terms' magnitudes of ListedClassExpSumsRef's, plus n * DBL_MIN absolute. `peaks`
/// (num_classes entries, or nullptr): also each class's largest listed log_lik (-infinity: none
/// listed), exactly, from the same pass (one masked max per class and vector), so that a class
/// the bail-out discarded whole costs no own-peak pass.
void ListedClassExpSums(const double* log_lik, const uint32_t* ids, size_t n, std::span<const double> table,
                        double shift, double weight_scale, size_t num_classes, double* sums,
                        double* peaks = nullptr);
/// Scalar reference: std::exp per listed exemplar, summed in list order.
void ListedClassExpSumsRef(const double* log_lik, const uint32_t* ids, size_t n, std::span<const double> table,
                           double shift, double weight_scale, size_t num_classes, double* sums,
                           double* peaks = nullptr);

/// The listed forms' ClassExpSumsAboutShifts (no weights): sums[k] = sum over j with k(j) == k of
/// exp(log_lik[j] - shifts[k]), each shifts[k] finite and >= the values of class k's listed
/// exemplars; the same precision as ListedClassExpSums' against its reference.
void ListedClassExpSumsAboutShifts(const double* log_lik, const uint32_t* ids, size_t n,
                                   std::span<const double> table, const double* shifts, size_t num_classes,
                                   double* sums);
/// Scalar reference: std::exp per listed exemplar, summed in list order.
void ListedClassExpSumsAboutShiftsRef(const double* log_lik, const uint32_t* ids, size_t n,
                                      std::span<const double> table, const double* shifts, size_t num_classes,
                                      double* sums);


}  // namespace ul::kernels

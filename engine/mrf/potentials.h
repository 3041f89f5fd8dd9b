// engine/mrf/potentials.h
// The learned potentials of paper Sect. 6.2: unary 1 - p(C^k|z) (eq. 20), spatial 1 - phi_ij
// from label co-occurrence counts (eqs. 21-22), temporal Potts (the intent of eqs. 23-24, which
// the paper prints the wrong way round; SPEC section 5), weighted by lambda_s and lambda_t.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/mrf/temporal_links.h"
#include "engine/status.h"

namespace ul::mrf {

/// theta_s(k) = 1 - p_k (eq. 20). kInvalidArgument when a p_k is not in [0, 1] or finite, or the
/// sum is off 1 by more than 1e-3 (names the index and the value).
Result<std::vector<float>> UnaryFromPosterior(std::span<const float> posterior);
/// The same into `cost` (as many entries as `posterior`; UL_CHECK), which is left partly written
/// on an error: window assembly writes each patch's costs into the model in place.
Status UnaryFromPosteriorInto(std::span<const float> posterior, std::span<float> cost);

/// How the window MRF weighs each patch by its size. The paper's energy (eq. 19) counts every
/// patch once, whatever its size, while per-point scoring weighs a patch by its points: a large
/// patch the classifier got right can be outvoted by small neighbours. A weighting multiplies
/// patch p's unary (eq. 20) by w_p = g(n_p) / mean_q g(n_q) over the window's patches (n: laser
/// points of the patch; the mean weight stays 1, so lambda_s / lambda_t keep their meaning), and
/// scales every edge between patches a and b (spatial and temporal) consistently, by
/// min(w_a, w_b): the smaller patch keeps the unary : pairwise balance of the paper's model, the
/// larger one is moved less (a small patch cannot drag a large one; a large one drags a small
/// one as before). Weighting the unaries alone lost on the held-out blocks (bench/RESULTS.md).
enum class PatchWeight {
  kUniform,     ///< g(n) = 1: w_p = 1, the paper's model
  kLogPoints,   ///< g(n) = log(1 + n)
  kSqrtPoints,  ///< g(n) = sqrt(n)
  kPoints,      ///< g(n) = n: the unary of a patch counts as the sum over its points
};
/// "uniform", "log_points", "sqrt_points", "points".
const char* PatchWeightName(PatchWeight weight);
std::optional<PatchWeight> ParsePatchWeight(std::string_view name);
/// Every weighting, in declaration order (uniform first).
std::vector<PatchWeight> AllPatchWeights();
std::vector<std::string> PatchWeightNames();  ///< their names, for command-line checks

/// w_p = g(n_p) / mean_q g(n_q) for the patches' point counts `patch_points` (all the patches
/// of one window). All 1 for kUniform, an empty list, or when every g(n_q) is 0.
std::vector<float> PatchWeights(PatchWeight weight, std::span<const size_t> patch_points);

/// An edge's scale min(w_a, w_b) is rounded to a power of 2^(1 / kPairScaleLevelsPerOctave)
/// (at most 9% off), so that a window shares a few matrices instead of one per edge; weights of
/// 1 give level 0, scale 1 exactly.
inline constexpr int kPairScaleLevelsPerOctave = 4;
inline constexpr int kMinPairScaleLevel = -10 * kPairScaleLevelsPerOctave;  ///< scale 2^-10
inline constexpr int kMaxPairScaleLevel = 10 * kPairScaleLevelsPerOctave;
inline constexpr int kNumPairScaleLevels = kMaxPairScaleLevel - kMinPairScaleLevel + 1;
/// round(log2(w) * kPairScaleLevelsPerOctave), clamped to the levels above (a weight of 0 or NaN
/// gives the smallest, an infinite one the largest).
int WeightScaleLevel(float weight);
/// The level of min(w_a, w_b): min(WeightScaleLevel(w_a), WeightScaleLevel(w_b)) (the rounding
/// is monotone), so a window finds each patch's level once, not each edge's.
int PairScaleLevel(float weight_a, float weight_b);
/// 2^(level / kPairScaleLevelsPerOctave); exactly 1 at level 0.
float PairScaleOfLevel(int level);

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

/// How each temporal link weighs its Potts cost lambda_t [i != j]: the paper's uniform term, or
/// a per-link scale s_e in [0, 1] (the cost becomes s_e lambda_t [i != j]) so that the term
/// stops carrying a patch's label across a link that says little about it.
enum class TemporalTerm {
  kPotts,         ///< s_e = 1 (SPEC section 5, the paper's intent of eqs. 23-24)
  kLinkStrength,  ///< s_e = shared points / points of the smaller patch (the link's evidence)
  kLinkOverlap,   ///< s_e = shared points / points of the larger patch: a small patch can
                  ///< neither drag a large one nor be dragged by it
  kConfidence,    ///< s_e = 1 - min(max_k p_a(k), max_k p_b(k)): strong only where an end is
                  ///< unsure, so a confident error does not overwrite a confident neighbour
  kAgreement,     ///< s_e = sum_k sqrt(p_a(k) p_b(k)) (Bhattacharyya): weak between ends whose
                  ///< classifiers disagree, so neither drags the other
  kPullCap,       ///< Potts, except where a patch's links to one frame would together cost
                  ///< more than one link to a patch of its own weight: there they are scaled
                  ///< down to that (PullCapScales)
};
/// "potts", "link_strength", "link_overlap", "confidence", "agreement", "pull_cap".
const char* TemporalTermName(TemporalTerm term);
std::optional<TemporalTerm> ParseTemporalTerm(std::string_view name);
/// Every term, in declaration order.
std::vector<TemporalTerm> AllTemporalTerms();
std::vector<std::string> TemporalTermNames();  ///< their names, for command-line checks

/// min(1, shared / min(earlier_points, later_points)); 0 when either patch is empty.
float LinkStrengthScale(int32_t shared_points, size_t earlier_points, size_t later_points);
/// min(1, shared / max(earlier_points, later_points)); 0 when either patch is empty.
float LinkOverlapScale(int32_t shared_points, size_t earlier_points, size_t later_points);
/// 1 - min(max_k p_a(k), max_k p_b(k)) for two posteriors of the same length.
float ConfidenceScale(std::span<const float> posterior_a, std::span<const float> posterior_b);
/// min(1, sum_k sqrt(p_a(k) p_b(k))) for two posteriors of the same length.
float AgreementScale(std::span<const float> posterior_a, std::span<const float> posterior_b);

/// The scales of one frame pair's links (all the links between the two frames) under
/// kPullCap, for patch weights `earlier_weights` and `later_weights` (PatchWeights; empty: all
/// 1). A patch's links are one-to-many where the other frame's segmentation cuts its object into
/// pieces (paper Sect. 6.1), and a link is made when it holds > 20% of the *smaller* patch's
/// points, so a large patch can link to a dozen small ones. Under Potts each link costs a full
/// lambda_t min(w_a, w_b), and the pieces together outweigh the large patch's unary however
/// sure its classifier is (on the demo city a car seen whole at p = 1.00 in three frames went
/// to tarmac through eight pieces of wheel and underside that the classifier took for tarmac;
/// bench/RESULTS.md "Session 6"). Here the pieces count as one link: with r_e = min(w_a, w_b)
/// (the edge scale BuildWindowMrf applies) and R_p = sum of r_e over patch p's links in `links`,
///   s_e = min(1, w_a / R_a, w_b / R_b),
/// so that a patch's links to one frame cost together at most lambda_t w_p, what one link to a
/// patch of its own weight costs. Patches within that budget (most: one or two links) keep the
/// paper's Potts cost, and a small patch linked to a large one keeps its full link unless the
/// large one is over budget. 0 for a link with no shared points (not a link);
/// kInvalidArgument for a link naming a negative patch or one without a weight.
Result<std::vector<float>> PullCapScales(std::span<const PatchLink> links,
                                         std::span<const float> earlier_weights,
                                         std::span<const float> later_weights);

/// The scale s_e of one temporal link under `term`: 1 for Potts, else the matching function
/// above, from the link's shared points, its two patches' point counts and their posteriors.
/// Not for kPullCap, whose scales depend on the link's neighbours (PullCapScales; UL_CHECK).
float TemporalLinkScale(TemporalTerm term, int32_t shared_points, size_t earlier_points,
                        size_t later_points, std::span<const float> earlier_posterior,
                        std::span<const float> later_posterior);

/// Per-link scales are rounded to multiples of 1 / kTemporalScaleSteps, so that a window shares
/// at most kTemporalScaleSteps temporal matrices (TRW-S pads and transposes each distinct matrix
/// once) instead of one per link; a link whose scale rounds to 0 is left out of the MRF.
inline constexpr int kTemporalScaleSteps = 8;
/// round(scale * kTemporalScaleSteps), scale clamped to [0, 1].
int TemporalScaleStep(float scale);

}  // namespace ul::mrf

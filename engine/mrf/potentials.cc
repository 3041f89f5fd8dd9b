// engine/mrf/potentials.cc
// Eqs. (20)-(24) of the paper, as cost vectors and matrices for PairwiseModel.
#include "engine/mrf/potentials.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>

namespace ul::mrf {
namespace {

// The names of an option enum's values, and the value of a name, from its list and namer.
template <typename Enum>
std::vector<std::string> NamesOf(const std::vector<Enum>& all, const char* (*name_of)(Enum)) {
  std::vector<std::string> names;
  for (Enum e : all) names.emplace_back(name_of(e));
  return names;
}
template <typename Enum>
std::optional<Enum> ValueNamed(std::string_view name, const std::vector<Enum>& all,
                               const char* (*name_of)(Enum)) {
  for (Enum e : all) {
    if (name == name_of(e)) return e;
  }
  return std::nullopt;
}

}  // namespace

Status UnaryFromPosteriorInto(std::span<const float> posterior, std::span<float> cost) {
  UL_CHECK(cost.size() == posterior.size());
  if (posterior.empty()) {
    return Status(ErrorCode::kInvalidArgument, "UnaryFromPosterior: empty posterior");
  }
  double sum = 0.0;
  for (size_t k = 0; k < posterior.size(); ++k) {
    const float p = posterior[k];
    if (!(p >= 0.0f && p <= 1.0f)) {
      return Status(ErrorCode::kInvalidArgument,
                    "UnaryFromPosterior: p[" + std::to_string(k) + "] = " + std::to_string(p) +
                        "; expected a probability in [0, 1]");
    }
    sum += p;
    cost[k] = 1.0f - p;
  }
  if (std::abs(sum - 1.0) > 1e-3) {
    return Status(ErrorCode::kInvalidArgument, "UnaryFromPosterior: the posterior sums to " +
                                                   std::to_string(sum) + "; expected 1");
  }
  return Status::Ok();
}

Result<std::vector<float>> UnaryFromPosterior(std::span<const float> posterior) {
  std::vector<float> cost(posterior.size());
  UL_RETURN_IF_ERROR(UnaryFromPosteriorInto(posterior, cost));
  return cost;
}

const char* PatchWeightName(PatchWeight weight) {
  switch (weight) {
    case PatchWeight::kLogPoints: return "log_points";
    case PatchWeight::kSqrtPoints: return "sqrt_points";
    case PatchWeight::kPoints: return "points";
    case PatchWeight::kUniform: break;
  }
  return "uniform";
}

std::vector<PatchWeight> AllPatchWeights() {
  return {PatchWeight::kUniform, PatchWeight::kLogPoints, PatchWeight::kSqrtPoints,
          PatchWeight::kPoints};
}

std::vector<std::string> PatchWeightNames() {
  return NamesOf(AllPatchWeights(), &PatchWeightName);
}

std::optional<PatchWeight> ParsePatchWeight(std::string_view name) {
  return ValueNamed(name, AllPatchWeights(), &PatchWeightName);
}

std::vector<float> PatchWeights(PatchWeight weight, std::span<const size_t> patch_points) {
  std::vector<float> w(patch_points.size(), 1.0f);
  if (weight == PatchWeight::kUniform || patch_points.empty()) return w;
  std::vector<double> g(patch_points.size());
  double sum = 0.0;
  for (size_t p = 0; p < patch_points.size(); ++p) {
    const double n = double(patch_points[p]);
    g[p] = weight == PatchWeight::kLogPoints    ? std::log1p(n)
           : weight == PatchWeight::kSqrtPoints ? std::sqrt(n)
                                                : n;
    sum += g[p];
  }
  if (!(sum > 0.0)) return w;
  const double mean = sum / double(g.size());
  for (size_t p = 0; p < g.size(); ++p) w[p] = float(g[p] / mean);
  return w;
}

int WeightScaleLevel(float weight) {
  if (!(weight > 0.0f)) return kMinPairScaleLevel;  // also NaN
  // Clamped before rounding: lround of an infinite weight's level has no defined value (the
  // same result for every level in range, as the clamp's bounds are integers).
  const double level = std::log2(double(weight)) * kPairScaleLevelsPerOctave;
  return int(std::lround(std::clamp(level, double(kMinPairScaleLevel), double(kMaxPairScaleLevel))));
}

int PairScaleLevel(float weight_a, float weight_b) {
  return std::min(WeightScaleLevel(weight_a), WeightScaleLevel(weight_b));
}

float PairScaleOfLevel(int level) {
  return level == 0 ? 1.0f : float(std::exp2(double(level) / kPairScaleLevelsPerOctave));
}

LabelCooccurrence::LabelCooccurrence(int num_classes)
    : k_(num_classes), counts_(size_t(num_classes) * num_classes, 0.0) {
  UL_CHECK(num_classes >= 1);
}

Result<LabelCooccurrence> LabelCooccurrence::FromCounts(int num_classes,
                                                        std::span<const double> counts) {
  if (num_classes < 1 || counts.size() != size_t(num_classes) * num_classes) {
    return Status(ErrorCode::kInvalidArgument,
                  "LabelCooccurrence: " + std::to_string(counts.size()) +
                      " counts for K = " + std::to_string(num_classes) + "; expected K*K");
  }
  LabelCooccurrence out(num_classes);
  for (int a = 0; a < num_classes; ++a) {
    for (int b = 0; b < num_classes; ++b) {
      const double v = counts[size_t(a) * num_classes + b];
      if (!(std::isfinite(v) && v >= 0.0) || v != counts[size_t(b) * num_classes + a]) {
        return Status(ErrorCode::kInvalidArgument,
                      "LabelCooccurrence: count (" + std::to_string(a) + ", " +
                          std::to_string(b) + ") = " + std::to_string(v) +
                          "; expected a finite count >= 0 equal to its transpose");
      }
      out.counts_[size_t(a) * num_classes + b] = v;
    }
  }
  return out;
}

void LabelCooccurrence::AddEdge(int a, int b) {
  UL_CHECK(a >= 0 && b >= 0 && a < k_ && b < k_);
  counts_[size_t(a) * k_ + b] += 1.0;
  if (a != b) counts_[size_t(b) * k_ + a] += 1.0;
}

double LabelCooccurrence::edges_touching(int a) const {
  double s = 0.0;
  for (int b = 0; b < k_; ++b) s += count(a, b);
  return s;
}

double LabelCooccurrence::Phi(int a, int b) const {
  const double joint = count(a, b);
  const double either = edges_touching(a) + edges_touching(b) - joint;
  return either > 0.0 ? joint / either : 0.0;
}

namespace {
Status CheckLambda(const char* fn, float lambda) {
  if (!(std::isfinite(lambda) && lambda >= 0.0f)) {
    return Status(ErrorCode::kInvalidArgument, std::string(fn) + ": lambda = " +
                                                   std::to_string(lambda) +
                                                   "; expected a finite weight >= 0");
  }
  return Status::Ok();
}
}  // namespace

Result<std::vector<float>> SpatialCostMatrix(const LabelCooccurrence& cooccurrence,
                                             float lambda_s) {
  UL_RETURN_IF_ERROR(CheckLambda("SpatialCostMatrix", lambda_s));
  const int K = cooccurrence.num_classes();
  std::vector<float> m(size_t(K) * K);
  for (int a = 0; a < K; ++a) {
    for (int b = 0; b < K; ++b) {
      m[size_t(a) * K + b] = float(lambda_s * (1.0 - cooccurrence.Phi(a, b)));
    }
  }
  return m;
}

Result<std::vector<float>> TemporalPottsMatrix(int num_classes, float lambda_t) {
  UL_RETURN_IF_ERROR(CheckLambda("TemporalPottsMatrix", lambda_t));
  if (num_classes < 1) {
    return Status(ErrorCode::kInvalidArgument, "TemporalPottsMatrix: K = " +
                                                   std::to_string(num_classes) +
                                                   "; expected >= 1");
  }
  std::vector<float> m(size_t(num_classes) * num_classes, 0.0f);
  for (int a = 0; a < num_classes; ++a) {
    for (int b = 0; b < num_classes; ++b) m[size_t(a) * num_classes + b] = a == b ? 0.0f : lambda_t;
  }
  return m;
}

const char* TemporalTermName(TemporalTerm term) {
  switch (term) {
    case TemporalTerm::kLinkStrength: return "link_strength";
    case TemporalTerm::kLinkOverlap: return "link_overlap";
    case TemporalTerm::kConfidence: return "confidence";
    case TemporalTerm::kAgreement: return "agreement";
    case TemporalTerm::kPullCap: return "pull_cap";
    case TemporalTerm::kPotts: break;
  }
  return "potts";
}

std::vector<TemporalTerm> AllTemporalTerms() {
  return {TemporalTerm::kPotts, TemporalTerm::kLinkStrength, TemporalTerm::kLinkOverlap,
          TemporalTerm::kConfidence, TemporalTerm::kAgreement, TemporalTerm::kPullCap};
}

std::vector<std::string> TemporalTermNames() {
  return NamesOf(AllTemporalTerms(), &TemporalTermName);
}

std::optional<TemporalTerm> ParseTemporalTerm(std::string_view name) {
  return ValueNamed(name, AllTemporalTerms(), &TemporalTermName);
}

float LinkStrengthScale(int32_t shared_points, size_t earlier_points, size_t later_points) {
  const size_t smaller = std::min(earlier_points, later_points);
  if (smaller == 0 || shared_points <= 0) return 0.0f;
  return std::min(1.0f, float(shared_points) / float(smaller));
}

float LinkOverlapScale(int32_t shared_points, size_t earlier_points, size_t later_points) {
  if (std::min(earlier_points, later_points) == 0 || shared_points <= 0) return 0.0f;
  return std::min(1.0f, float(shared_points) / float(std::max(earlier_points, later_points)));
}

float ConfidenceScale(std::span<const float> posterior_a, std::span<const float> posterior_b) {
  UL_CHECK(posterior_a.size() == posterior_b.size() && !posterior_a.empty());
  const float conf_a = *std::max_element(posterior_a.begin(), posterior_a.end());
  const float conf_b = *std::max_element(posterior_b.begin(), posterior_b.end());
  return std::clamp(1.0f - std::min(conf_a, conf_b), 0.0f, 1.0f);
}

float AgreementScale(std::span<const float> posterior_a, std::span<const float> posterior_b) {
  UL_CHECK(posterior_a.size() == posterior_b.size() && !posterior_a.empty());
  double bc = 0.0;
  for (size_t k = 0; k < posterior_a.size(); ++k) {
    bc += std::sqrt(double(std::max(posterior_a[k], 0.0f)) * double(std::max(posterior_b[k], 0.0f)));
  }
  return float(std::min(bc, 1.0));
}

float TemporalLinkScale(TemporalTerm term, int32_t shared_points, size_t earlier_points,
                        size_t later_points, std::span<const float> earlier_posterior,
                        std::span<const float> later_posterior) {
  switch (term) {
    case TemporalTerm::kLinkStrength: return LinkStrengthScale(shared_points, earlier_points, later_points);
    case TemporalTerm::kLinkOverlap: return LinkOverlapScale(shared_points, earlier_points, later_points);
    case TemporalTerm::kConfidence: return ConfidenceScale(earlier_posterior, later_posterior);
    case TemporalTerm::kAgreement: return AgreementScale(earlier_posterior, later_posterior);
    case TemporalTerm::kPullCap:
      UL_CHECK(!"TemporalLinkScale: pull_cap scales a whole link set at once; call PullCapScales");
      break;
    case TemporalTerm::kPotts: break;
  }
  return 1.0f;
}

Result<std::vector<float>> PullCapScales(std::span<const PatchLink> links,
                                         std::span<const float> earlier_weights,
                                         std::span<const float> later_weights) {
  int32_t max_earlier = -1, max_later = -1;
  for (const PatchLink& l : links) {
    if (l.earlier < 0 || l.later < 0) {
      return Status(ErrorCode::kInvalidArgument,
                    "PullCapScales: link (" + std::to_string(l.earlier) + ", " +
                        std::to_string(l.later) + ") names a negative patch");
    }
    max_earlier = std::max(max_earlier, l.earlier);
    max_later = std::max(max_later, l.later);
  }
  for (auto [weights, max_patch, which] :
       {std::tuple{earlier_weights, max_earlier, "earlier"},
        std::tuple{later_weights, max_later, "later"}}) {
    if (!weights.empty() && size_t(max_patch + 1) > weights.size()) {
      return Status(ErrorCode::kInvalidArgument,
                    std::string("PullCapScales: a link names ") + which + " patch " +
                        std::to_string(max_patch) + " of " + std::to_string(weights.size()) +
                        " weighted patches");
    }
  }
  const auto weight = [](std::span<const float> w, int32_t p) {
    return w.empty() ? 1.0 : double(w[size_t(p)]);
  };
  std::vector<double> earlier_pull(size_t(max_earlier + 1), 0.0);
  std::vector<double> later_pull(size_t(max_later + 1), 0.0);
  for (const PatchLink& l : links) {
    if (l.shared_points <= 0) continue;
    const double r = std::min(weight(earlier_weights, l.earlier), weight(later_weights, l.later));
    earlier_pull[size_t(l.earlier)] += r;
    later_pull[size_t(l.later)] += r;
  }
  std::vector<float> scales;
  scales.reserve(links.size());
  for (const PatchLink& l : links) {
    if (l.shared_points <= 0) {
      scales.push_back(0.0f);
      continue;
    }
    double s = 1.0;
    const double pa = earlier_pull[size_t(l.earlier)], pb = later_pull[size_t(l.later)];
    if (pa > 0.0) s = std::min(s, weight(earlier_weights, l.earlier) / pa);
    if (pb > 0.0) s = std::min(s, weight(later_weights, l.later) / pb);
    scales.push_back(float(s));
  }
  return scales;
}

int TemporalScaleStep(float scale) {
  if (!(scale > 0.0f)) return 0;  // also NaN
  return int(std::lround(std::min(scale, 1.0f) * float(kTemporalScaleSteps)));
}

}  // namespace ul::mrf

// engine/mrf/trws.cc
// TRW-S (Kolmogorov 2006, Fig. 3): one stored message per edge, always the one pointing in the
// direction of the pass that reads it next; the bound is accumulated during the backward pass as
// the sum of the normalisation constants of node beliefs and of the messages sent.
#include "engine/mrf/trws.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/mrf/trws_passes.h"

namespace ul::mrf {

namespace {

// The iterations; `reference` runs the scalar passes (trws_passes.h) instead of the vector ones.
SolveResult RunTrws(const PairwiseModel& model, const internal::MessageGraph& g,
                    const TrwsOptions& options, bool reference) {
  const int N = g.num_nodes;

  // gamma_i = 1 / n_i, n_i = number of monotone chains through i (Kolmogorov 2006, Sect. 4).
  std::vector<float> gamma(N, 1.0f);
  for (int i = 0; i < N; ++i) {
    const int lower = g.adj_mid[i] - g.adj_begin[i];
    const int higher = g.adj_begin[i + 1] - g.adj_mid[i];
    gamma[i] = 1.0f / float(std::max(1, std::max(lower, higher)));
  }
  std::vector<float> msg(g.a.size() * g.padded, 0.0f);
  std::vector<int> labels;

  SolveResult result;
  result.energy = std::numeric_limits<double>::infinity();
  result.lower_bound = -std::numeric_limits<double>::infinity();
  internal::IcmScratch icm;
  // Per direction, the last labelling read off the messages and what polishing it gave: once
  // the messages settle they give the same labelling every iteration, and ICM and the energy
  // are functions of it, so they are not recomputed.
  struct Reading {
    std::vector<int> read, polished;
    double energy = 0.0;
  } last[2];
  auto consider = [&](bool descending) {
    Reading& seen = last[descending ? 1 : 0];
    if (reference) {
      internal::ExtractStoredLabelsRef(g, descending, msg.data(), &labels);
    } else {
      internal::ExtractStoredLabels(g, descending, msg.data(), &labels);
    }
    const Reading& other = last[descending ? 0 : 1];
    if (labels != seen.read && labels == other.read) {
      seen = other;  // the other direction read the same labelling: the same polish
    } else if (labels != seen.read) {
      seen.read = labels;
      if (reference) {
        internal::PolishIcmRef(g, options.polish_sweeps, &labels);
      } else {
        internal::PolishIcm(g, options.polish_sweeps, &labels, &icm);
      }
      seen.polished = labels;
      // Polishing often lands on the best labelling already seen (on KITTI 02, 13 of 60
      // polished labellings): its energy is known, and the ~95k-term sum is not taken again.
      seen.energy = labels == result.labels ? result.energy : model.Energy(labels);
    }
    if (seen.energy < result.energy) {
      result.energy = seen.energy;
      result.labels = seen.polished;
    }
  };
  const IterationTimer timer;
  const int every = std::max(1, options.labels_every);
  for (int iter = 1; iter <= options.max_iterations; ++iter) {
    // Labels this iteration? The last iteration is not known in advance when a tolerance may
    // stop it, so tolerance stops are only taken on labelling iterations.
    const bool label_now = iter % every == 0 || iter == options.max_iterations;
    // Forward pass: messages to higher nodes.
    (reference ? internal::TrwsForwardPassRef : internal::TrwsForwardPass)(g, gamma.data(),
                                                                           msg.data());
    // Every stored message now points to the higher node: a labelling in descending order.
    if (label_now) consider(/*descending=*/true);
    // Backward pass: messages to lower nodes, and the bound.
    const double bound =
        (reference ? internal::TrwsBackwardPassRef : internal::TrwsBackwardPass)(
            g, gamma.data(), msg.data(), model.constant());
    if (label_now) consider(/*descending=*/false);
    const double previous = result.lower_bound;
    result.lower_bound = bound;
    result.iterations = iter;
    result.bound_history.push_back(bound);
    result.energy_history.push_back(result.energy);
    if (!label_now) continue;
    if (options.gap_tolerance >= 0 &&
        result.energy - bound <= options.gap_tolerance * std::max(1.0, std::abs(result.energy))) {
      result.converged = true;
      break;
    }
    if (options.bound_tolerance >= 0 && iter > 1 &&
        bound - previous <= options.bound_tolerance * std::max(1.0, std::abs(bound))) {
      result.converged = true;
      break;
    }
  }
  timer.Finish(&result);
  return result;
}

Result<SolveResult> Solve(const PairwiseModel& model, const TrwsOptions& options,
                          bool reference) {
  UL_RETURN_IF_ERROR(model.Validate());
  if (options.max_iterations < 1) {
    return Status(ErrorCode::kInvalidArgument, "SolveTrws: max_iterations is " +
                                                   std::to_string(options.max_iterations) +
                                                   "; expected >= 1");
  }
  const internal::MessageGraph g = internal::BuildMessageGraph(model);
  return RunTrws(model, g, options, reference);
}

}  // namespace

Result<SolveResult> SolveTrws(const PairwiseModel& model, const TrwsOptions& options) {
  return Solve(model, options, /*reference=*/false);
}

namespace internal {
Result<SolveResult> SolveTrwsReference(const PairwiseModel& model, const TrwsOptions& options) {
  return Solve(model, options, /*reference=*/true);
}
}  // namespace internal

}  // namespace ul::mrf

// engine/mrf/trws.cc
// TRW-S (Kolmogorov 2006, Fig. 3): one stored message per edge, always the one pointing in the
// direction of the pass that reads it next; the bound is accumulated during the backward pass as
// the sum of the normalisation constants of node beliefs and of the messages sent.
#include "engine/mrf/trws.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/mrf/message_graph.h"

namespace ul::mrf {

namespace {

// The iterations, with the padded width P fixed at compile time when kP > 0 so that every
// per-label loop is a fixed number of vector operations; kP = 0 reads P from the graph.
template <int kP>
SolveResult RunTrws(const PairwiseModel& model, const internal::MessageGraph& g,
                    const TrwsOptions& options) {
  const int N = g.num_nodes, L = g.num_labels;
  const int P = kP > 0 ? kP : g.padded;

  // gamma_i = 1 / n_i, n_i = number of monotone chains through i (Kolmogorov 2006, Sect. 4).
  std::vector<float> gamma(N, 1.0f);
  for (int i = 0; i < N; ++i) {
    const int lower = g.adj_mid[i] - g.adj_begin[i];
    const int higher = g.adj_begin[i + 1] - g.adj_mid[i];
    gamma[i] = 1.0f / float(std::max(1, std::max(lower, higher)));
  }
  std::vector<float> msg(g.a.size() * P, 0.0f);
  std::vector<float> d_store(P), h_store(P);
  float* d = d_store.data();
  float* h = h_store.data();

  // D_i = theta_i + all messages into i.
  auto belief = [&](int i) {
    const float* u = g.unary.data() + size_t(i) * P;
    for (int c = 0; c < P; ++c) d[c] = u[c];
    for (int k = g.adj_begin[i]; k < g.adj_begin[i + 1]; ++k) {
      const float* m = msg.data() + size_t(g.adj[k]) * P;
      for (int c = 0; c < P; ++c) d[c] += m[c];
    }
  };
  // Replaces edge e's message (pointing at i) by the one from i: min_xi gamma D - m + theta.
  auto send = [&](int i, int e, const float* matrix) -> float {
    float* m = msg.data() + size_t(e) * P;
    const float gi = gamma[i];
    for (int c = 0; c < P; ++c) h[c] = gi * d[c] - m[c];
    if constexpr (kP > 0) {
      return internal::MinConvolveFixed<kP>(h, matrix, L, m);
    } else {
      return internal::MinConvolve(h, matrix, L, P, m);
    }
  };

  SolveResult result;
  result.energy = std::numeric_limits<double>::infinity();
  result.lower_bound = -std::numeric_limits<double>::infinity();
  auto consider = [&](std::vector<int> labels) {
    internal::PolishIcm(g, options.polish_sweeps, &labels);
    const double energy = model.Energy(labels);
    if (energy < result.energy) {
      result.energy = energy;
      result.labels = std::move(labels);
    }
  };
  auto stored = [&](int e) { return static_cast<const float*>(msg.data() + size_t(e) * P); };
  const IterationTimer timer;
  const int every = std::max(1, options.labels_every);
  for (int iter = 1; iter <= options.max_iterations; ++iter) {
    // Labels this iteration? The last iteration is not known in advance when a tolerance may
    // stop it, so tolerance stops are only taken on labelling iterations.
    const bool label_now = iter % every == 0 || iter == options.max_iterations;
    for (int i = 0; i < N; ++i) {  // forward pass: messages to higher nodes
      belief(i);
      for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {
        const int e = g.adj[k];
        send(i, e, g.forward[e]);
      }
    }
    // Every stored message now points to the higher node: a labelling in descending order.
    if (label_now) consider(internal::ExtractLabels(g, /*descending=*/true, stored));
    double bound = model.constant();
    for (int i = N - 1; i >= 0; --i) {  // backward pass: messages to lower nodes, and the bound
      belief(i);
      float dmin = d[0];
      for (int c = 1; c < L; ++c) dmin = std::min(dmin, d[c]);
      for (int c = 0; c < L; ++c) d[c] -= dmin;
      bound += dmin;
      for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {
        const int e = g.adj[k];
        bound += send(i, e, g.backward[e]);
      }
    }
    if (label_now) consider(internal::ExtractLabels(g, /*descending=*/false, stored));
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

}  // namespace

Result<SolveResult> SolveTrws(const PairwiseModel& model, const TrwsOptions& options) {
  UL_RETURN_IF_ERROR(model.Validate());
  if (options.max_iterations < 1) {
    return Status(ErrorCode::kInvalidArgument, "SolveTrws: max_iterations is " +
                                                   std::to_string(options.max_iterations) +
                                                   "; expected >= 1");
  }
  const internal::MessageGraph g = internal::BuildMessageGraph(model);
  SolveResult result = g.padded == 8    ? RunTrws<8>(model, g, options)
                       : g.padded == 16 ? RunTrws<16>(model, g, options)
                                        : RunTrws<0>(model, g, options);
  return result;
}

}  // namespace ul::mrf

// engine/mrf/bp.cc
// Loopy min-sum BP with damping over the padded message layout of message_graph.h.
#include "engine/mrf/bp.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "engine/mrf/message_graph.h"

namespace ul::mrf {

Result<SolveResult> SolveBp(const PairwiseModel& model, const BpOptions& options) {
  UL_RETURN_IF_ERROR(model.Validate());
  if (options.max_iterations < 1 || !(options.damping >= 0.0 && options.damping < 1.0)) {
    return Status(ErrorCode::kInvalidArgument,
                  "SolveBp: max_iterations " + std::to_string(options.max_iterations) +
                      " (expected >= 1), damping " + std::to_string(options.damping) +
                      " (expected in [0, 1))");
  }
  const internal::MessageGraph g = internal::BuildMessageGraph(model);
  const int N = g.num_nodes, L = g.num_labels, P = g.padded;
  const size_t E = g.a.size();
  std::vector<float> to_b(E * P, 0.0f), to_a(E * P, 0.0f);
  std::vector<float> d(P), h(P), fresh(P);
  const float keep = float(options.damping), take = 1.0f - keep;
  float max_change = 0.0f;

  auto belief = [&](int i) {
    const float* u = g.unary.data() + size_t(i) * P;
    for (int c = 0; c < P; ++c) d[c] = u[c];
    for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {  // i == b: read messages a -> b
      const float* m = to_b.data() + size_t(g.adj[k]) * P;
      for (int c = 0; c < P; ++c) d[c] += m[c];
    }
    for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {
      const float* m = to_a.data() + size_t(g.adj[k]) * P;
      for (int c = 0; c < P; ++c) d[c] += m[c];
    }
  };
  // out: the message leaving i, reverse: the one arriving at i over the same edge.
  auto send = [&](float* out, const float* reverse, const float* matrix) {
    for (int c = 0; c < P; ++c) h[c] = d[c] - reverse[c];
    internal::MinConvolve(h.data(), matrix, L, P, fresh.data());
    float lo = std::numeric_limits<float>::infinity();
    for (int c = 0; c < L; ++c) {
      fresh[c] = take * fresh[c] + keep * out[c];
      lo = std::min(lo, fresh[c]);
    }
    for (int c = 0; c < L; ++c) {
      const float v = fresh[c] - lo;
      max_change = std::max(max_change, std::abs(v - out[c]));
      out[c] = v;
    }
  };

  SolveResult result;
  result.energy = std::numeric_limits<double>::infinity();
  result.lower_bound = -std::numeric_limits<double>::infinity();
  const IterationTimer timer;
  for (int iter = 1; iter <= options.max_iterations; ++iter) {
    max_change = 0.0f;
    for (int i = 0; i < N; ++i) {
      belief(i);
      for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {
        const size_t e = g.adj[k];
        send(to_b.data() + e * P, to_a.data() + e * P, g.forward(e));
      }
    }
    for (int i = N - 1; i >= 0; --i) {
      belief(i);
      for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {
        const size_t e = g.adj[k];
        send(to_a.data() + e * P, to_b.data() + e * P, g.backward(e));
      }
    }
    std::vector<int> labels = internal::ExtractLabels(
        g, /*descending=*/false, [&](int e) { return static_cast<const float*>(to_a.data() + size_t(e) * P); });
    const double energy = model.Energy(labels);
    if (energy < result.energy) {
      result.energy = energy;
      result.labels = std::move(labels);
    }
    result.iterations = iter;
    result.energy_history.push_back(result.energy);
    if (options.tolerance >= 0 && max_change <= options.tolerance) {
      result.converged = true;
      break;
    }
  }
  timer.Finish(&result);
  return result;
}

}  // namespace ul::mrf

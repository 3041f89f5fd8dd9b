// engine/mrf/icm.cc
// ICM over per-node adjacency lists; costs evaluated on the unpadded model matrices.
#include "engine/mrf/icm.h"

#include <limits>
#include <string>

namespace ul::mrf {

Result<SolveResult> SolveIcm(const PairwiseModel& model, const IcmOptions& options) {
  UL_RETURN_IF_ERROR(model.Validate());
  const int N = model.num_nodes(), L = model.num_labels();
  if (options.max_iterations < 1) {
    return Status(ErrorCode::kInvalidArgument, "SolveIcm: max_iterations is " +
                                                   std::to_string(options.max_iterations) +
                                                   "; expected >= 1");
  }
  std::vector<int> x(N);
  if (options.initial.empty()) {
    for (int i = 0; i < N; ++i) {
      const auto u = model.unary(i);
      int best = 0;
      for (int k = 1; k < L; ++k) best = u[k] < u[best] ? k : best;
      x[i] = best;
    }
  } else {
    if (options.initial.size() != size_t(N)) {
      return Status(ErrorCode::kInvalidArgument,
                    "SolveIcm: initial labelling has " + std::to_string(options.initial.size()) +
                        " labels; expected " + std::to_string(N));
    }
    for (int i = 0; i < N; ++i) {
      if (options.initial[i] < 0 || options.initial[i] >= L) {
        return Status(ErrorCode::kInvalidArgument,
                      "SolveIcm: initial label of node " + std::to_string(i) + " is " +
                          std::to_string(options.initial[i]) + "; expected [0, " +
                          std::to_string(L) + ")");
      }
    }
    x = options.initial;
  }
  // Incident edges per node (CSR).
  std::vector<int> begin(N + 1, 0), adj;
  for (const Edge& e : model.edges()) ++begin[e.s + 1], ++begin[e.t + 1];
  for (int i = 0; i < N; ++i) begin[i + 1] += begin[i];
  adj.resize(begin[N]);
  std::vector<int> fill(begin.begin(), begin.end() - 1);
  for (size_t k = 0; k < model.num_edges(); ++k) {
    adj[fill[model.edges()[k].s]++] = int(k);
    adj[fill[model.edges()[k].t]++] = int(k);
  }

  SolveResult result;
  result.lower_bound = -std::numeric_limits<double>::infinity();
  std::vector<double> local(L);
  for (int iter = 1; iter <= options.max_iterations; ++iter) {
    bool changed = false;
    for (int i = 0; i < N; ++i) {
      const auto u = model.unary(i);
      for (int k = 0; k < L; ++k) local[k] = u[k];
      for (int j = begin[i]; j < begin[i + 1]; ++j) {
        const Edge& e = model.edges()[adj[j]];
        const auto m = model.matrix(e.matrix);
        if (e.s == i) {
          for (int k = 0; k < L; ++k) local[k] += m[size_t(k) * L + x[e.t]];
        } else {
          for (int k = 0; k < L; ++k) local[k] += m[size_t(x[e.s]) * L + k];
        }
      }
      int best = x[i];
      for (int k = 0; k < L; ++k) best = local[k] < local[best] ? k : best;
      changed |= best != x[i];
      x[i] = best;
    }
    result.iterations = iter;
    result.energy_history.push_back(model.Energy(x));
    if (!changed) {
      result.converged = true;
      break;
    }
  }
  result.energy = model.Energy(x);
  result.labels = std::move(x);
  return result;
}

}  // namespace ul::mrf

// engine/mrf/pairwise_model.h
// The pairwise MRF energy of paper Sect. 6.2, eq. (19): E(x) = sum_s theta_s(x_s) +
// sum_(s,t) theta_st(x_s, x_t), the common input of every solver in engine/mrf.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <chrono>
#include <vector>

#include "engine/status.h"

namespace ul::mrf {

/// Cost standing for "impossible" (a zero probability in a UAI table, a label beyond a node's
/// cardinality). Finite so that message arithmetic never meets inf - inf.
inline constexpr float kHardCost = 1e9f;

/// One undirected edge; its cost is matrix(matrix)[x_s * L + x_t].
struct Edge {
  int32_t s = 0;       ///< first node
  int32_t t = 0;       ///< second node (!= s)
  int32_t matrix = 0;  ///< index into the model's matrix pool
};

/// N nodes with L labels each, float costs (energies are summed in double). Edges refer to a pool
/// of L x L matrices so that windows built from a few learned matrices (spatial, temporal) share
/// them, while general models (UAI files, random benchmarks) give every edge its own.
/// Not thread-safe to mutate; const methods are thread-safe.
class PairwiseModel {
 public:
  PairwiseModel() = default;
  /// `num_labels` >= 1; unary costs start at 0.
  PairwiseModel(int num_nodes, int num_labels);

  int num_nodes() const { return num_nodes_; }
  int num_labels() const { return num_labels_; }
  size_t num_edges() const { return edges_.size(); }
  size_t num_matrices() const { return num_matrices_; }

  /// The L unary costs of `node` (theta_s, eq. 20).
  std::span<float> unary(int node) {
    return {unary_.data() + size_t(node) * num_labels_, size_t(num_labels_)};
  }
  std::span<const float> unary(int node) const {
    return {unary_.data() + size_t(node) * num_labels_, size_t(num_labels_)};
  }

  /// Adds an L x L row-major cost matrix (row = label of the edge's s) and returns its index.
  /// kInvalidArgument if the size is not L*L or a value is not finite.
  Result<int> AddMatrix(std::span<const float> costs);
  /// kInvalidArgument unless 0 <= s, t < N, s != t and `matrix` exists. Inline: a window adds
  /// ~94k edges, and the call with its Status was a quarter of assembling it.
  Status AddEdge(int s, int t, int matrix) {
    if (s < 0 || t < 0 || s >= num_nodes_ || t >= num_nodes_ || s == t || matrix < 0 ||
        size_t(matrix) >= num_matrices_) {
      return EdgeError(s, t, matrix);
    }
    edges_.push_back({s, t, matrix});
    return Status::Ok();
  }
  /// Room for `n` edges in all, so that adding them does not reallocate.
  void ReserveEdges(size_t n) { edges_.reserve(n); }

  const std::vector<Edge>& edges() const { return edges_; }
  std::span<const float> matrix(int index) const {
    const size_t l2 = size_t(num_labels_) * num_labels_;
    return {matrices_.data() + size_t(index) * l2, l2};
  }
  /// A constant added to every energy (UAI scope-0 factors); default 0.
  double constant() const { return constant_; }
  void set_constant(double c) { constant_ = c; }

  /// E(x) in double. `labels` must have N entries in [0, L) (UL_CHECK: a bug otherwise).
  double Energy(std::span<const int> labels) const;

  /// kInvalidArgument naming the node and value when a unary cost is not finite.
  Status Validate() const;

 private:
  int num_nodes_ = 0;
  int num_labels_ = 1;
  Status EdgeError(int s, int t, int matrix) const;  // AddEdge's message

  std::vector<float> unary_;     // N x L
  std::vector<float> matrices_;  // pool, each L x L
  size_t num_matrices_ = 0;      // matrices_.size() / (L * L), kept: AddEdge checks it per edge
  std::vector<Edge> edges_;
  double constant_ = 0.0;
};

/// The labelling, its energy and (TRW-S only) the lower bound, with the per-iteration history that
/// tests check (bound never decreasing).
struct SolveResult {
  std::vector<int> labels;             ///< one label per node
  double energy = 0.0;                 ///< E(labels), double
  double lower_bound = 0.0;            ///< TRW-S dual bound; -inf for solvers without one
  int iterations = 0;                  ///< iterations run
  bool converged = false;              ///< stopped on a tolerance, not the iteration limit
  std::vector<double> bound_history;   ///< bound after each iteration (TRW-S)
  std::vector<double> energy_history;  ///< best energy after each iteration
  /// Wall time of the iterations divided by their number (TRW-S, BP), milliseconds; excludes
  /// building the padded message layout. For benchmarks.
  double ms_per_iteration = 0.0;
  /// The same in CPU time of the calling thread: on a shared, overloaded machine the figure
  /// that reflects the code rather than the scheduler.
  double cpu_ms_per_iteration = 0.0;
};

/// CPU time of the calling thread in milliseconds (CLOCK_THREAD_CPUTIME_ID).
double ThreadCpuMs();

/// Times a solver's iterations from construction; Finish() stores wall and thread-CPU
/// milliseconds per iteration (result->iterations, at least 1) in `result`.
class IterationTimer {
 public:
  IterationTimer() : wall_start_(std::chrono::steady_clock::now()), cpu_start_ms_(ThreadCpuMs()) {}
  void Finish(SolveResult* result) const;

 private:
  std::chrono::steady_clock::time_point wall_start_;
  double cpu_start_ms_;
};

}  // namespace ul::mrf

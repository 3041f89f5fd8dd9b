// engine/mrf/pairwise_model.cc
// Storage and energy evaluation (eq. 19) of the pairwise MRF.
#include "engine/mrf/pairwise_model.h"

#include <algorithm>

#include <cmath>
#include <string>
#include <ctime>

namespace ul::mrf {

PairwiseModel::PairwiseModel(int num_nodes, int num_labels)
    : num_nodes_(num_nodes), num_labels_(num_labels) {
  UL_CHECK(num_nodes >= 0 && num_labels >= 1);
  unary_.assign(size_t(num_nodes) * num_labels, 0.0f);
}

Result<int> PairwiseModel::AddMatrix(std::span<const float> costs) {
  const size_t l2 = size_t(num_labels_) * num_labels_;
  if (costs.size() != l2) {
    return Status(ErrorCode::kInvalidArgument,
                  "PairwiseModel::AddMatrix: got " + std::to_string(costs.size()) +
                      " costs; expected L*L = " + std::to_string(l2));
  }
  for (size_t i = 0; i < l2; ++i) {
    if (!std::isfinite(costs[i])) {
      return Status(ErrorCode::kInvalidArgument,
                    "PairwiseModel::AddMatrix: cost " + std::to_string(i) + " is not finite");
    }
  }
  const int index = int(num_matrices());
  matrices_.insert(matrices_.end(), costs.begin(), costs.end());
  ++num_matrices_;
  return index;
}

Status PairwiseModel::EdgeError(int s, int t, int matrix) const {
  if (s < 0 || t < 0 || s >= num_nodes_ || t >= num_nodes_ || s == t) {
    return Status(ErrorCode::kInvalidArgument,
                  "PairwiseModel::AddEdge: edge (" + std::to_string(s) + ", " +
                      std::to_string(t) + ") needs two distinct nodes in [0, " +
                      std::to_string(num_nodes_) + ")");
  }
  return Status(ErrorCode::kInvalidArgument,
                "PairwiseModel::AddEdge: matrix " + std::to_string(matrix) + " does not exist");
}

double PairwiseModel::Energy(std::span<const int> labels) const {
  UL_CHECK(labels.size() == size_t(num_nodes_));
  double e = constant_;
  for (int s = 0; s < num_nodes_; ++s) {
    UL_CHECK(labels[s] >= 0 && labels[s] < num_labels_);
    e += unary_[size_t(s) * num_labels_ + labels[s]];
  }
  for (const Edge& edge : edges_) {
    e += matrix(edge.matrix)[size_t(labels[edge.s]) * num_labels_ + labels[edge.t]];
  }
  return e;
}

Status PairwiseModel::Validate() const {
  for (size_t i = 0; i < unary_.size(); ++i) {
    if (!std::isfinite(unary_[i])) {
      return Status(ErrorCode::kInvalidArgument,
                    "PairwiseModel: unary cost of node " + std::to_string(i / num_labels_) +
                        ", label " + std::to_string(i % num_labels_) + " is not finite");
    }
  }
  return Status::Ok();
}

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

void IterationTimer::Finish(SolveResult* result) const {
  const int n = std::max(1, result->iterations);
  result->ms_per_iteration =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_start_)
          .count() / n;
  result->cpu_ms_per_iteration = (ThreadCpuMs() - cpu_start_ms_) / n;
}

}  // namespace ul::mrf

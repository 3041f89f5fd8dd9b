// engine/mrf/random_model.h
// Random pairwise models with general (non-metric, asymmetric) matrices for the solver tests
// against brute force and the TRW-S speed benchmark (paper Sect. 6.3: linear in edges,
// quadratic in labels).
#pragma once

#include <cstdint>

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

struct RandomModelSpec {
  int num_nodes = 10;
  int num_labels = 3;
  /// Edges; ignored for trees (N - 1 edges, each node joined to a random earlier one).
  int num_edges = 15;
  bool tree = false;
  /// > 0: the second node of a loopy edge lies within this many indices of the first, as in
  /// patch graphs numbered frame by frame; 0: any pair.
  int locality = 0;
  uint64_t seed = 1;
};

/// Unary and pairwise costs uniform in [0, 1); one matrix per edge; no self loops or repeats.
PairwiseModel MakeRandomModel(const RandomModelSpec& spec);

}  // namespace ul::mrf

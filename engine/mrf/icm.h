// engine/mrf/icm.h
// Iterated conditional modes (Besag 1986): greedy coordinate descent on eq. (19), the simplest
// baseline next to TRW-S and BP (paper Sect. 6.3).
#pragma once

#include <vector>

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

struct IcmOptions {
  int max_iterations = 100;  ///< sweeps over all nodes, >= 1
  /// Start labelling (N labels in [0, L)); empty: each node's cheapest unary label.
  std::vector<int> initial = {};
};

/// Sweeps nodes in order, giving each the label that minimises its local energy given its
/// neighbours, until a sweep changes nothing (converged) or the limit. Energy never increases.
/// kInvalidArgument on a bad model, options or initial labelling.
Result<SolveResult> SolveIcm(const PairwiseModel& model, const IcmOptions& options = {});

}  // namespace ul::mrf

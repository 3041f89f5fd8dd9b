// engine/mrf/bp.h
// Loopy max-product belief propagation (min-sum form, Pearl 1988), with damping: the baseline
// solver of paper Sect. 6.3 for eq. (19).
#pragma once

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

struct BpOptions {
  int max_iterations = 100;  ///< >= 1; one iteration = a forward and a backward sweep
  /// new message = (1 - damping) * computed + damping * old, in [0, 1).
  double damping = 0.5;
  /// Stop once no message entry changes by more than this; negative: never.
  double tolerance = 1e-6;
};

/// Sequential sweeps in node order and back (the schedule of TRW-S with all weights 1), two
/// messages per edge, normalised to minimum 0. Returns the lowest-energy labelling seen;
/// lower_bound is -inf (BP has none). kInvalidArgument on a bad model or options.
Result<SolveResult> SolveBp(const PairwiseModel& model, const BpOptions& options = {});

}  // namespace ul::mrf

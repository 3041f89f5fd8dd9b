// engine/mrf/trws.h
// Sequential tree-reweighted message passing, TRW-S (Kolmogorov 2006), the MRF solver of paper
// Sect. 6.3: minimises eq. (19) and reports the dual lower bound, which never decreases.
#pragma once

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

struct TrwsOptions {
  int max_iterations = 100;  ///< >= 1; one iteration = a forward and a backward pass
  /// Stop once the bound rises by <= bound_tolerance * max(1, |bound|) in an iteration;
  /// negative: never.
  double bound_tolerance = 1e-6;
  /// Stop once energy - bound <= gap_tolerance * max(1, |energy|) (the labelling is then
  /// provably optimal up to that gap); negative: never.
  double gap_tolerance = 1e-9;
  /// Sweeps of ICM (icm.h) run from every labelling read off the messages; they only lower its
  /// energy. TRW-S's own labelling comes from a bound that is not tight on frustrated graphs; on
  /// small random models these sweeps take its mean excess over the optimum from 0.0060 to
  /// 0.0028 (BP: 0.0040). 0: none.
  int polish_sweeps = 5;
  /// Labellings are read off the messages (twice: after each pass) every this many iterations
  /// and at the last one; they cost about a third of an iteration. The gap test runs then.
  int labels_every = 1;
};

/// Runs TRW-S with the node order as the monotone-chain order (nodes numbered frame by frame
/// make chains follow the scene). Node i sends messages with weight 1 / max(#lower, #higher
/// neighbours). Messages are float, padded to 8 labels; bound and energies are summed in double.
/// Returns the best labelling seen (lowest energy over the iterations) and the bound of the last
/// iteration. kInvalidArgument if the model is invalid or max_iterations < 1.
Result<SolveResult> SolveTrws(const PairwiseModel& model, const TrwsOptions& options = {});

}  // namespace ul::mrf

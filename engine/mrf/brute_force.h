// engine/mrf/brute_force.h
// Exact minimisation of eq. (19) by enumeration, the ground truth the solver tests compare with.
#pragma once

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

/// Tries all L^N labellings; lower_bound = energy (exact). kInvalidArgument when L^N > 2^24.
Result<SolveResult> SolveBruteForce(const PairwiseModel& model);

}  // namespace ul::mrf

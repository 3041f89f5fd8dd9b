// engine/mrf/brute_force.cc
// Odometer enumeration of all labellings.
#include "engine/mrf/brute_force.h"

#include <cmath>
#include <limits>
#include <string>

namespace ul::mrf {

Result<SolveResult> SolveBruteForce(const PairwiseModel& model) {
  UL_RETURN_IF_ERROR(model.Validate());
  const int N = model.num_nodes(), L = model.num_labels();
  if (double(N) * std::log2(double(L)) > 24.0) {
    return Status(ErrorCode::kInvalidArgument,
                  "SolveBruteForce: " + std::to_string(L) + "^" + std::to_string(N) +
                      " labellings is more than 2^24");
  }
  std::vector<int> x(N, 0);
  SolveResult result;
  result.energy = std::numeric_limits<double>::infinity();
  while (true) {
    const double e = model.Energy(x);
    if (e < result.energy) result.energy = e, result.labels = x;
    int i = 0;
    while (i < N && ++x[i] == L) x[i++] = 0;
    if (i == N) break;
  }
  result.lower_bound = result.energy;
  result.iterations = 1;
  result.converged = true;
  return result;
}

}  // namespace ul::mrf

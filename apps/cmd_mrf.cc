// apps/cmd_mrf.cc
// `urbanlabel mrf solve FILE.uai`: runs the MRF solvers of paper Sect. 6.3 (TRW-S, loopy BP,
// ICM) on a pairwise MARKOV model in the UAI competition format and prints labelling, energy and
// bound.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "apps/command_registry.h"
#include "engine/mrf/bp.h"
#include "engine/mrf/icm.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/uai.h"

namespace ul::app {
namespace {

struct MrfSolveArgs {
  std::string file;
  std::string solver = "trws";
  int iterations = 100;
};

int RunMrfSolve(const MrfSolveArgs& args) {
  auto model = mrf::ReadUai(args.file);
  if (!model.ok()) throw CommandError{model.status().message()};
  const auto t0 = std::chrono::steady_clock::now();
  Result<mrf::SolveResult> result = Status(ErrorCode::kInternal, "no solver ran");
  if (args.solver == "trws") {
    result = mrf::SolveTrws(*model, {.max_iterations = args.iterations});
  } else if (args.solver == "bp") {
    result = mrf::SolveBp(*model, {.max_iterations = args.iterations});
  } else {
    result = mrf::SolveIcm(*model, {.max_iterations = args.iterations});
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!result.ok()) throw CommandError{args.file + ": " + result.status().message()};
  std::printf("model: %s (%d variables, %d labels, %zu pairwise factors)\n", args.file.c_str(),
              model->num_nodes(), model->num_labels(), model->num_edges());
  std::printf("solver: %s, %d iterations (%s), %.3f ms\n", args.solver.c_str(),
              result->iterations, result->converged ? "converged" : "iteration limit", ms);
  std::printf("energy: %.9g\n", result->energy);
  if (std::isfinite(result->lower_bound)) {
    std::printf("bound: %.9g\n", result->lower_bound);
  } else {
    std::printf("bound: none (%s gives no bound)\n", args.solver.c_str());
  }
  std::printf("labels:");
  for (int x : result->labels) std::printf(" %d", x);
  std::printf("\n");
  return 0;
}

const CommandRegistrar kMrfSolve{
    "mrf solve", "Minimise a pairwise MRF read from a UAI MARKOV file (TRW-S, BP or ICM)",
    [](CLI::App* sub) -> std::function<int()> {
      auto args = std::make_shared<MrfSolveArgs>();
      sub->add_option("file", args->file, "model in the UAI format (MARKOV, pairwise factors)")
          ->required();
      sub->add_option("--solver", args->solver, "trws (default), bp or icm")
          ->check(CLI::IsMember({"trws", "bp", "icm"}));
      sub->add_option("--iterations", args->iterations, "iteration limit (default 100)")
          ->check(CLI::PositiveNumber);
      return [args] { return RunMrfSolve(*args); };
    }};

}  // namespace
}  // namespace ul::app

// engine/frontend/config_problem.cc
// The front end's message for an out-of-range setting (the config parser words its own).
#include "engine/frontend/config_problem.h"

namespace ul::frontend {

Status ConfigProblemStatus(const char* where, const std::optional<ConfigProblem>& problem) {
  if (!problem) return Status::Ok();
  return Status(ErrorCode::kInvalidArgument,
                std::string(where) + ": " + problem->field + " = " + problem->value + "; expected " + problem->expected);
}

}  // namespace ul::frontend

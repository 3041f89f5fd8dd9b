// apps/command_registry.h
// Each apps/cmd_*.cc registers its subcommand with a static CommandRegistrar, so adding a
// command touches one file. Names with a space ("bench kernels") nest under a parent.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "engine/status.h"

namespace CLI {
class App;
}

namespace ul::app {

/// Declares a subcommand's options on `sub` and returns the function that runs it (exit code).
using CommandSetup = std::function<std::function<int()>(CLI::App* sub)>;

struct CommandSpec {
  std::string name;         ///< "info" or "bench kernels"
  std::string description;  ///< one line for --help
  CommandSetup setup;
};

std::vector<CommandSpec>& Registry();

struct CommandRegistrar {
  CommandRegistrar(std::string name, std::string description, CommandSetup setup) {
    Registry().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

/// Thrown by commands for runtime failures; main prints "urbanlabel: <message>" and exits 1.
struct CommandError {
  std::string message;
};

/// Throws CommandError with the status' message when it is an error.
inline void ThrowIfError(const Status& status) {
  if (!status.ok()) throw CommandError{status.message()};
}

/// The value of `result`, or CommandError with its message.
template <typename T>
T ValueOrThrow(Result<T> result) {
  ThrowIfError(result.status());
  return std::move(result).value();
}

}  // namespace ul::app

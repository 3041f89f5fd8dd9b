// apps/main.cc
// The `urbanlabel` CLI: builds the subcommand tree from the registry, parses, runs.
// Usage errors exit 2, runtime failures exit 1 with "urbanlabel: <message>".
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <map>
#include <memory>
#include <new>
#include <sstream>

#include "apps/command_registry.h"
#include "simd/targets.h"

namespace ul::app {
std::vector<CommandSpec>& Registry() {
  static std::vector<CommandSpec> registry;
  return registry;
}
}  // namespace ul::app

int main(int argc, char** argv) {
  using ul::app::Registry;
  CLI::App app{
      "urbanlabel: labels urban scenes (camera + lidar + odometry) with a generative bag-of-words\n"
      "classifier and a spatio-temporal MRF (Posner, Cummins & Newman 2009)."};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Print help for every subcommand");

  std::map<std::string, CLI::App*> parents;
  std::map<CLI::App*, std::function<int()>> runners;
  for (auto& spec : Registry()) {
    CLI::App* parent = &app;
    std::string leaf = spec.name;
    if (const auto space = spec.name.find(' '); space != std::string::npos) {
      const std::string group = spec.name.substr(0, space);
      leaf = spec.name.substr(space + 1);
      auto& p = parents[group];
      if (p == nullptr) {
        p = app.add_subcommand(group, group + " tools (see `urbanlabel " + group + " --help`)");
        p->require_subcommand(1);
      }
      parent = p;
    }
    CLI::App* sub = parent->add_subcommand(leaf, spec.description);
    runners[sub] = spec.setup(sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  if (!ul::simd::ApplySimdTargetFromEnv()) {
    std::fprintf(stderr, "urbanlabel: UL_SIMD_TARGET names a SIMD target this machine lacks\n");
    return 2;
  }
  try {
    for (auto& [sub, run] : runners) {
      if (sub->parsed()) return run();
    }
    std::fprintf(stderr, "urbanlabel: no subcommand given (see --help)\n");
    return 2;
  } catch (const ul::app::CommandError& e) {
    std::fprintf(stderr, "urbanlabel: %s\n", e.message.c_str());
    return 1;
  } catch (const std::bad_alloc&) {
    // Training's largest holding is the frames' features: they can leave the heap.
    std::fprintf(stderr,
                 "urbanlabel: out of memory (std::bad_alloc). train and tune keep the training features "
                 "in a mapped scratch file with --spill-features always; a smaller exemplars.max_per_class "
                 "makes models smaller\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "urbanlabel: %s\n", e.what());
    return 1;
  }
}

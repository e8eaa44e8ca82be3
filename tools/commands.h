#pragma once
// Subcommand registry: each tools/cmd_*.cpp defines a static Registration that adds its
// CLI11 subcommand (setup) and what it does (run, returning the exit code).
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace occ::tools {

struct Command {
  std::function<void(CLI::App&)> setup;
  std::function<int()> run;
  CLI::App* sub = nullptr;
};

inline std::vector<Command>& commands() {
  static std::vector<Command> cmds;
  return cmds;
}

// A subcommand group shared by several files (e.g. "bench" for bench ops / train / infer).
inline CLI::App* group(CLI::App& app, const std::string& name, const std::string& desc) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == name) return sub;
  CLI::App* g = app.add_subcommand(name, desc);
  g->require_subcommand(1);
  return g;
}

// Usage: static Registration reg([](CLI::App& app, Command& self) {...}, run_fn);
struct Registration {
  template <class Setup, class Run>
  Registration(Setup setup, Run run) {
    auto& cmds = commands();
    cmds.push_back({});
    size_t i = cmds.size() - 1;
    cmds[i].setup = [setup, i](CLI::App& app) { commands()[i].sub = setup(app); };
    cmds[i].run = run;
  }
};

}  // namespace occ::tools

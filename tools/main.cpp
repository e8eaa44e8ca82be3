// occflow: one CLI with subcommands. Each subcommand lives in its own tools/cmd_*.cpp and
// registers itself through tools/commands.h.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <exception>

#include "tools/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"occflow: unsupervised optical flow with occlusion inpainting, on Vulkan"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "occflow 0.1.0");
  auto& cmds = occ::tools::commands();
  for (auto& c : cmds) c.setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version print and succeed; every usage error exits 1 (README), not
    // CLI11's own codes (105 and up).
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }
  try {
    for (auto& c : cmds)
      if (c.sub && c.sub->parsed()) return c.run();
  } catch (const std::exception& e) {
    fmt::print(stderr, "occflow: error: {}\n", e.what());
    return 1;
  }
  return 0;
}

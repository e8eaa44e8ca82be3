// occflow: one CLI with subcommands. Each subcommand lives in its own tools/cmd_*.cpp and
// registers itself through tools/commands.h.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <exception>

#include "dist/agreement.h"
#include "dist/communicator.h"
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
  int rc = 0;
  try {
    for (auto& c : cmds)
      if (c.sub && c.sub->parsed()) {
        rc = c.run();
        break;
      }
  } catch (const occ::dist::RankFailure& e) {
    // Every rank of a data-parallel run knows this error (dist/agreement.h): rank 0 says it
    // and all end normally, with the same exit status.
    const occ::dist::Communicator* w = occ::dist::started_world();
    if (!w || w->is_root()) fmt::print(stderr, "occflow: error: {}\n", e.what());
    rc = 1;
  } catch (const std::exception& e) {
    const occ::dist::Communicator* w = occ::dist::started_world();
    if (!w || !w->distributed()) {
      fmt::print(stderr, "occflow: error: {}\n", e.what());
      occ::dist::finalize();
      return 1;
    }
    // One rank's own failure: the others may wait for it in a collective, so it ends them.
    fmt::print(stderr, "occflow: error: rank {}: {}\n", w->rank(), e.what());
    occ::dist::abort_all(1);
  }
  occ::dist::finalize();
  return rc;
}

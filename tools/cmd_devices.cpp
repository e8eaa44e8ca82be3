// occflow devices: lists the Vulkan devices and which one would be chosen.
#include <fmt/format.h>

#include "engine/runtime/context.h"
#include "tools/commands.h"

namespace {

int run_devices() {
  auto devs = occ::Context::list_devices();
  fmt::print("{:>5}  {:<40} {:<10} {:>10}  {}\n", "index", "name", "type", "memory", "driver");
  for (const auto& d : devs)
    fmt::print("{:>5}  {:<40} {:<10} {:>7.1f} GB  {}\n", d.index, d.name, d.type,
               d.device_local_bytes / 1e9, d.driver);
  occ::ContextOptions o;
  o.quiet = true;
  occ::Context ctx(o);
  fmt::print("selected: {} ({}; OCCFLOW_DEVICE or --device picks another)\n", ctx.info().name,
             ctx.info().index);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) { return app.add_subcommand("devices", "List Vulkan devices"); },
    run_devices);

}  // namespace

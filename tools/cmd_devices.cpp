// occflow devices: lists the Vulkan devices in the default order (and why) and which one
// is chosen.
#include <fmt/format.h>

#include <cstdlib>

#include "engine/runtime/context.h"
#include "engine/runtime/lavapipe_width.h"
#include "tools/commands.h"

namespace {

int run_devices() {
  auto devs = occ::Context::list_devices();
  fmt::print("{:>5}  {:>5}  {:<40} {:<10} {:>10}  {:<24} {}\n", "order", "index", "name", "type",
             "memory", "driver", "why");
  int order = 0;
  for (const auto& r : occ::Context::device_order(devs)) {
    const auto& d = devs[r.index];
    fmt::print("{:>5}  {:>5}  {:<40} {:<10} {:>7.1f} GB  {:<24} {}\n", ++order, d.index, d.name,
               d.type, d.device_local_bytes / 1e9, d.driver, r.why);
  }
  occ::ContextOptions o;
  o.quiet = true;
  occ::Context ctx(o);
  fmt::print("selected: {} ({}; OCCFLOW_DEVICE or --device picks another)\n", ctx.info().name,
             ctx.info().index);
  // lavapipe's vector width: who chose it, and where its compiled shaders are cached.
  const occ::LavapipeWidth& w = occ::prepare_lavapipe_width();
  fmt::print("lavapipe vector width: {} bits ({}){}\n", w.bits, w.why,
             w.shader_cache.empty() ? "" : fmt::format("; Mesa shader cache {}", w.shader_cache));
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) { return app.add_subcommand("devices", "List Vulkan devices"); },
    run_devices);

}  // namespace

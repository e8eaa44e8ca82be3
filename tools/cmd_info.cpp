// occflow info: parameter counts per module and the forward cost at a given size.
#include <fmt/format.h>

#include <fstream>

#include "net/config.h"
#include "net/layout.h"
#include "tools/arg_parse.h"
#include "tools/commands.h"

namespace {

std::string g_preset = "paper", g_config, g_size = "320x320";

int run_info() {
  occ::net::ModelConfig c;
  if (!g_config.empty()) {
    std::ifstream f(g_config);
    if (!f) throw std::runtime_error(g_config + ": cannot open the model config");
    nlohmann::json j;
    try {
      f >> j;
    } catch (const std::exception& e) {
      throw std::runtime_error(g_config + ": not valid JSON (" + e.what() + ")");
    }
    try {
      c = occ::net::ModelConfig::from_json(j);
    } catch (const occ::net::ConfigError& e) {
      throw std::runtime_error(g_config + ": " + e.what());
    }
  } else {
    c = occ::net::ModelConfig::preset_named(g_preset);
  }
  int h = 0, w = 0;
  if (!occ::tools::parse_hw(g_size, h, w) || h <= 0 || w <= 0)
    throw std::runtime_error("--size must be HxW, e.g. 320x320");
  fmt::print("model: {} (final_refine {}, corr_normalize {})\n", c.preset,
             c.final_refine ? "on" : "off",
             occ::net::ModelConfig::corr_normalize_name(c.corr_normalize));
  fmt::print("{:<12} {:>12}\n", "module", "parameters");
  int64_t total = 0, backbone = 0;
  for (const auto& m : occ::net::parameter_counts(c)) {
    fmt::print("{:<12} {:>12L}\n", m.module, m.params);
    total += m.params;
    if (m.module != "appflow") backbone += m.params;
  }
  fmt::print("{:<12} {:>12L}\n{:<12} {:>12L}\n", "backbone", backbone, "total", total);
  fmt::print("forward cost at {}x{} (padded to a multiple of 64), one pair, both directions:\n", h,
             w);
  fmt::print("  refinement on : {:.2f} GFLOP\n  refinement off: {:.2f} GFLOP\n",
             occ::net::forward_gflop(c, h, w, {true}), occ::net::forward_gflop(c, h, w, {false}));
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand("info", "Parameter counts and forward cost of a model");
      s->add_option("--preset", g_preset, "paper | lite")->check(CLI::IsMember({"paper", "lite"}));
      s->add_option("--config", g_config, "A model config JSON (overrides --preset)");
      s->add_option("--size", g_size, "Input size HxW");
      return s;
    },
    run_info);

}  // namespace

// occflow bench ops: every registered op benchmark (conformance/*_bench.cpp) as a table
// of median time and GFLOP/s or GB/s, optionally as JSON.
#include <fmt/format.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "conformance/bench.h"
#include "engine/runtime/context.h"
#include "tools/commands.h"
#include "tools/conv_tuning_flag.h"
#include "tools/host_info.h"

namespace {

std::string g_device, g_json, g_filter, g_conv_tuning;
int g_repeats = 5;
bool g_quick = false;

std::string describe(const nlohmann::json& p) {
  std::string s;
  for (auto it = p.begin(); it != p.end(); ++it) {
    if (!s.empty()) s += " ";
    s += it.key() + "=" + it.value().dump();
  }
  return s;
}

int run_bench_ops() {
  occ::ContextOptions o;
  o.device = g_device;
  occ::Context ctx(o);
  occ::tools::apply_conv_tuning(ctx, g_conv_tuning);
  occ::conf::BenchRun run(ctx, g_repeats, g_quick);
  int matched = 0;
  for (auto& s : occ::conf::bench_suites())
    if (g_filter.empty() || s.name.find(g_filter) != std::string::npos) {
      s.fn(run);
      ++matched;
    }
  if (matched == 0)
    throw std::invalid_argument(fmt::format("--filter '{}' matches no bench suite", g_filter));
  fmt::print("device: {}\nhost: {}\nconv2d: {}\n", ctx.info().name, occ::tools::host_cpu(),
             occ::ops::conv2d_tuning(ctx).str());
  fmt::print("{:<14} {:<12} {:>10} {:>10}  {}\n", "op", "pass", "median ms", "GFLOP/s|GB/s",
             "shape");
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& r : run.results()) {
    std::string rate = r.gflops >= 0 ? fmt::format("{:.2f} GF", r.gflops)
                       : r.gbps >= 0 ? fmt::format("{:.2f} GB", r.gbps)
                                     : "-";
    fmt::print("{:<14} {:<12} {:>10.3f} {:>12}  {}\n", r.op, r.pass, r.median_ms, rate,
               describe(r.params));
    nlohmann::json row = r.params;
    row["op"] = r.op;
    row["pass"] = r.pass;
    row["median_ms"] = r.median_ms;
    if (r.gflops >= 0) row["gflops"] = r.gflops;
    if (r.gbps >= 0) row["gbps"] = r.gbps;
    rows.push_back(row);
  }
  if (!g_json.empty()) {
    std::ofstream f(g_json);
    if (!f) throw std::runtime_error("cannot write " + g_json);
    f << nlohmann::json{{"device", ctx.info().name},
                        {"host_cpu", occ::tools::host_cpu()},
                        {"ops", rows}}
             .dump(2)
      << "\n";
  }
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* bench = occ::tools::group(app, "bench", "Measure throughput");
      auto* s = bench->add_subcommand("ops", "Every op's forward and backward at training shapes");
      s->add_option("--device", g_device, "Device index or name substring");
      s->add_option("--json", g_json, "Also write the results as JSON");
      s->add_option("--filter", g_filter, "Only suites whose name contains this");
      s->add_option("--repeats", g_repeats, "Timed runs per case (median reported)");
      s->add_flag("--quick", g_quick, "Smaller shapes");
      s->add_option("--conv-tuning", g_conv_tuning, occ::tools::kConvTuningHelp);
      return s;
    },
    run_bench_ops);

}  // namespace

// occflow conformance: runs the shader conformance suites on the chosen device and prints
// op, pass, cases, worst error and status; exit 1 if any case fails.
#include <fmt/format.h>

#include <map>
#include <tuple>

#include "conformance/harness.h"
#include "engine/runtime/context.h"
#include "tools/commands.h"

namespace {

std::string g_device, g_filter;
bool g_quick = false, g_verbose = false;
uint64_t g_seed = 20261213;

int run_conformance() {
  occ::ContextOptions o;
  o.device = g_device;
  occ::Context ctx(o);
  auto results = occ::conf::run_suites(ctx, g_filter, g_quick, g_seed);
  if (results.empty())
    throw std::invalid_argument(
        fmt::format("--filter '{}' matches no conformance suite", g_filter));
  struct Row {
    int cases = 0, failed = 0;
    double worst = 0, tol = 0;
    std::string worst_shape;
  };
  std::map<std::tuple<std::string, std::string>, Row> rows;
  for (const auto& r : results) {
    Row& row = rows[{r.op, r.pass}];
    ++row.cases;
    if (!r.ok) ++row.failed;
    if (!(r.error <= row.worst) || row.cases == 1) {
      row.worst = r.error;
      row.tol = r.tol;
      row.worst_shape = r.shape;
    }
    if (g_verbose || !r.ok)
      fmt::print("{:<4} {:<14} {:<12} {:<40} err {:.3e} tol {:.1e} {}\n", r.ok ? "ok" : "FAIL",
                 r.op, r.pass, r.shape, r.error, r.tol, r.note);
  }
  fmt::print("\ndevice: {}\n", ctx.info().name);
  fmt::print("{:<16} {:<14} {:>6} {:>11} {:>9}  {:<6} {}\n", "op", "pass", "cases", "worst err",
             "tol", "status", "worst case");
  int failed = 0;
  for (const auto& [key, row] : rows) {
    fmt::print("{:<16} {:<14} {:>6} {:>11.3e} {:>9.1e}  {:<6} {}\n", std::get<0>(key),
               std::get<1>(key), row.cases, row.worst, row.tol, row.failed ? "FAIL" : "ok",
               row.worst_shape);
    failed += row.failed;
  }
  if (ctx.validation_messages())
    fmt::print("validation layer: {} message(s)\n", ctx.validation_messages());
  fmt::print("{} passed, {} failed\n", results.size() - failed, failed);
  return failed || ctx.validation_messages() ? 1 : 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand("conformance", "Check every shader against its CPU reference");
      s->add_option("--device", g_device, "Device index or name substring");
      s->add_option("--filter", g_filter, "Only suites whose name contains this");
      s->add_option("--seed", g_seed, "Seed of the random inputs");
      s->add_flag("--quick", g_quick, "Fewer, smaller cases");
      s->add_flag("-v,--verbose", g_verbose, "Print every case");
      return s;
    },
    run_conformance);

}  // namespace

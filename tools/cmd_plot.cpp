// occflow plot: a run's own charts from its log (loss terms, validation EPE, out-of-frame
// fraction), or with --compare one validation metric of several runs on one chart
// (docs/TRAINING.md). A RUN is a run folder (its log.jsonl) or a log file, optionally named
// LABEL=RUN; runs given the same label are averaged (the seeds of one configuration).
#include <fmt/format.h>

#include <filesystem>
#include <map>

#include "tools/commands.h"
#include "train/plot.h"
#include "train/plot_compare.h"

namespace {

namespace fs = std::filesystem;

struct Opts {
  std::vector<std::string> runs;
  std::string out, metric = "epe", title;
  bool compare = false;
} g;

// LABEL=PATH, unless what precedes '=' looks like a path itself.
std::pair<std::string, fs::path> labelled_log(const std::string& arg) {
  const size_t eq = arg.find('=');
  const bool labelled = eq != std::string::npos && eq > 0 && arg.find('/') > eq;
  fs::path path = labelled ? fs::path(arg.substr(eq + 1)) : fs::path(arg);
  if (fs::is_directory(path)) path /= "log.jsonl";  // a missing log is named when it is read
  return {labelled ? arg.substr(0, eq) : arg, path};
}

int run_own_plots() {
  if (g.runs.size() != 1)
    throw std::runtime_error(fmt::format(
        "plot: {} runs given; one run's charts take one log (several: --compare)", g.runs.size()));
  const fs::path log = labelled_log(g.runs[0]).second;
  const fs::path prefix = g.out.empty() ? log.parent_path() / "plot" : fs::path(g.out);
  for (auto& p : occ::train::plot_log(log, prefix)) fmt::print("{}\n", p.string());
  return 0;
}

int run_compare() {
  if (g.out.empty()) throw std::runtime_error("plot --compare: name the chart with --out FILE.png");
  if (fs::path(g.out).extension() != ".png")
    throw std::runtime_error(fmt::format("--out {}: the chart is a PNG (name it *.png)", g.out));
  std::vector<occ::train::LabelledRuns> groups;
  std::map<std::string, size_t> index;
  for (const std::string& arg : g.runs) {
    auto [label, path] = labelled_log(arg);
    auto [it, fresh] = index.try_emplace(label, groups.size());
    if (fresh) groups.push_back({label, {}});
    groups[it->second].logs.push_back(path);
  }
  const std::string title = g.title.empty()
                                ? fmt::format("validation {} of {} run{}", g.metric, g.runs.size(),
                                              g.runs.size() == 1 ? "" : "s")
                                : g.title;
  occ::train::plot_validation(groups, g.metric, title, g.out);
  fmt::print("wrote {} ({} line{})\n", g.out, groups.size(), groups.size() == 1 ? "" : "s");
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "plot", "PNG charts of a training log, or of several runs' validation (--compare)");
      s->add_option("runs", g.runs,
                    "RUN or LABEL=RUN: a run folder or its log.jsonl (with --compare, runs "
                    "sharing a label are averaged)")
          ->required();
      s->add_option("-o,--out", g.out,
                    "Output prefix (default: beside the log); with --compare the PNG file");
      s->add_flag("--compare", g.compare, "One chart of a validation metric, a line a label");
      s->add_option("--metric", g.metric,
                    "With --compare: epe | epe_noc | epe_occ | epe_oof | epe_occ_in")
          ->check(CLI::IsMember(occ::train::validation_metrics()));
      s->add_option("--title", g.title, "With --compare: the chart's title");
      return s;
    },
    [] { return g.compare ? run_compare() : run_own_plots(); });

}  // namespace

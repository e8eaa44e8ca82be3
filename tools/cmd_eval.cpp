// occflow eval: SPEC §7 metrics of the network (--model) and/or baselines (--method) on a
// labelled dataset (docs/INFERENCE.md): EPE all / noc / occ, Fl-all on KITTI, per pair and
// overall (pixel-weighted), the zero-flow EPE beside, seconds per pair. Markdown tables on
// stdout, --json FILE for machines.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <fstream>
#include <memory>
#include <sstream>

#include "data/classical.h"
#include "data/dataset.h"
#include "data/evaluation.h"
#include "engine/io/safetensors.h"
#include "net/inference.h"
#include "tools/commands.h"
#include "tools/default_model.h"
#include "tools/flow_tools.h"

namespace {

namespace fs = std::filesystem;
using namespace occ;

struct Opts {
  std::string dataset, root, split, model, json, device;
  std::vector<std::string> methods;
  size_t max_pairs = 0;
  bool no_refine = false;
} o;

const std::vector<std::string> kDatasets = {
    "chairs", "sintel-clean", "sintel-final", "kitti2012", "kitti2015", "middlebury", "synth"};

std::vector<std::string> all_methods() {
  std::vector<std::string> m = {"zero", "gt"};
  for (const auto& c : data::classical_methods()) m.push_back(c);
  return m;
}

int run_eval() {
  if (std::find(kDatasets.begin(), kDatasets.end(), o.dataset) == kDatasets.end())
    throw std::invalid_argument(fmt::format("eval: unknown dataset '{}' (one of {})", o.dataset,
                                            fmt::join(kDatasets, ", ")));
  std::vector<std::string> methods;  // split "a,b" and repeated --method
  for (const auto& m : o.methods) {
    std::stringstream ss(m);
    for (std::string part; std::getline(ss, part, ',');)
      if (!part.empty()) methods.push_back(part);
  }
  const auto known = all_methods();
  for (const auto& m : methods)
    if (std::find(known.begin(), known.end(), m) == known.end())
      throw std::invalid_argument(
          fmt::format("eval: unknown method '{}' (one of {})", m, fmt::join(known, ", ")));
  // No --method: the model alone, the default one unless --model names another.
  if (methods.empty() || o.model == "default") o.model = tools::resolve_model(o.model);
  if (!o.model.empty() && !fs::exists(o.model))
    throw std::invalid_argument(fmt::format("{}: model checkpoint not found", o.model));

  std::unique_ptr<data::Dataset> ds = data::open_dataset(o.dataset, o.root, o.split);
  if (!ds->has_ground_truth())
    throw std::invalid_argument(fmt::format("eval: {} at {} has no ground-truth flow (split '{}')",
                                            o.dataset, o.root, o.split));

  struct Job {
    std::string name;
    data::FlowEstimator fn;
  };
  std::vector<Job> jobs;
  std::unique_ptr<net::FlowPredictor> pred;
  if (!o.model.empty()) {
    net::PredictorOptions po;
    po.context.device = o.device;
    po.context.quiet = true;
    if (o.no_refine) po.refine = false;
    pred = std::make_unique<net::FlowPredictor>(o.model, po);
    jobs.push_back({"model:" + fs::path(o.model).filename().string(), [&](const data::Sample& s) {
                      net::FlowPrediction p =
                          pred->predict(tools::view(s.img1), tools::view(s.img2));
                      return tools::to_flow(p.w, p.h, p.flow);
                    }});
  }
  size_t unavailable = 0;
  for (const auto& m : methods) {
    if (m == "zero") {
      jobs.push_back(
          {m, [](const data::Sample& s) { return data::FlowField(s.img1.w, s.img1.h); }});
    } else if (m == "gt") {
      jobs.push_back({m, [](const data::Sample& s) { return *s.flow; }});
    } else if (!data::classical_method_available(m)) {
      fmt::print(stderr, "occflow: eval: {}\n", data::classical_unavailable_reason(m));
      ++unavailable;
    } else {
      jobs.push_back(
          {m, [m](const data::Sample& s) { return data::classical_flow(m, s.img1, s.img2); }});
    }
  }
  if (jobs.empty()) {
    fmt::print(stderr, "occflow: eval: none of the methods asked for is available\n");
    return 1;
  }

  const size_t n = o.max_pairs ? std::min(o.max_pairs, ds->size()) : ds->size();
  std::vector<data::Evaluation> evals;
  for (const auto& job : jobs) {
    fmt::print(stderr, "{} on {} ({} pairs){}\n", job.name, o.dataset, n,
               pred && job.name.rfind("model:", 0) == 0
                   ? fmt::format(", device {}", pred->context().info().name)
                   : "");
    tools::Progress bar(n, "pairs");
    evals.push_back(data::evaluate_dataset(*ds, o.dataset, job.name, job.fn, o.max_pairs,
                                           [&](size_t done, size_t) { bar.update(done); }));
    for (const auto& name : evals.back().empty_pairs)
      fmt::print(stderr,
                 "occflow: warning: pair {} has no valid ground-truth pixel; its EPE is left "
                 "out (\"-\", null in JSON)\n",
                 name);
    fmt::print("{}\n", data::evaluation_markdown(evals.back()));
  }
  if (evals.size() > 1) fmt::print("{}\n", data::comparison_markdown(evals));

  if (!o.json.empty()) {
    nlohmann::json j;
    if (evals.size() == 1) {
      j = data::evaluation_json(evals[0]);
    } else {
      j = nlohmann::json::array();
      for (const auto& e : evals) j.push_back(data::evaluation_json(e));
    }
    write_file_atomic(o.json, j.dump(2) + "\n");
    fmt::print("wrote {}\n", o.json);
  }
  if (unavailable)
    fmt::print(stderr, "occflow: eval: {} method(s) skipped as unavailable\n", unavailable);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "eval", "EPE (all / noc / occ) and Fl-all of the network or classical baselines");
      s->add_option("--dataset", o.dataset,
                    "chairs | sintel-clean | sintel-final | kitti2012 | kitti2015 | middlebury | "
                    "synth")
          ->required();
      s->add_option("--root", o.root, "Dataset root folder")->required();
      s->add_option("--split", o.split, "Dataset split (default: the labelled training one)");
      s->add_option("--model", o.model,
                    "Checkpoint to evaluate (.safetensors; \"default\" or, with no --method, "
                    "left out: models/default.safetensors)");
      s->add_option("--method", o.methods,
                    "zero | gt | dis (= dis-medium) | dis-ultrafast | dis-fast | dis-medium | "
                    "farneback | deepflow | tvl1; repeat or comma-separate for several");
      s->add_option("--max-pairs", o.max_pairs, "Evaluate only the first K pairs")
          ->check(CLI::Range(1, 100000000));
      s->add_option("--json", o.json,
                    "Write the results as JSON (an array of them for several methods)");
      s->add_flag("--no-refine", o.no_refine, "Run the network without the refinement blocks");
      s->add_option("--device", o.device, "Device index or name substring (--model)");
      return s;
    },
    run_eval);

}  // namespace

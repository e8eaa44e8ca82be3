// occflow eval: SPEC §7 metrics of the network (--model) and/or baselines (--method) on a
// labelled dataset (docs/INFERENCE.md): EPE all / noc / occ, Fl-all on KITTI, per pair and
// overall (pixel-weighted), the zero-flow EPE beside, seconds per pair. Markdown tables on
// stdout, --json FILE for machines. --adapt N[,N...] adapts the model to each pair first
// (tools/eval_adapt.h).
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
#include "tools/conv_tuning_flag.h"
#include "tools/default_model.h"
#include "tools/eval_adapt.h"
#include "tools/flow_tools.h"

namespace {

namespace fs = std::filesystem;
using namespace occ;

struct Opts {
  std::string dataset, root, split, model, json, device;
  std::vector<std::string> methods;
  size_t max_pairs = 0;
  bool no_refine = false;
  std::string adapt, adapt_log;
  tools::AdaptFlags adapt_flags;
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

  std::vector<int> counts;
  if (!o.adapt.empty()) {
    if (o.model.empty())
      throw std::invalid_argument("eval: --adapt adapts a model; give --model (or no --method)");
    counts = tools::parse_adapt_counts(o.adapt);
    tools::AdaptFlags check = o.adapt_flags;
    check.steps = std::max(1, counts.back());
    tools::check_adapt_flags(check);
  } else {
    tools::check_adapt_flags(o.adapt_flags);  // recipe flags without --adapt are an error
    if (!o.adapt_log.empty()) throw std::invalid_argument("--adapt-log needs --adapt N");
  }
  std::unique_ptr<data::Dataset> ds = data::open_dataset(o.dataset, o.root, o.split);
  if (!ds->has_ground_truth())
    throw std::invalid_argument(fmt::format("eval: {} at {} has no ground-truth flow (split '{}')",
                                            o.dataset, o.root, o.split));

  struct Job {
    std::string name;
    data::FlowEstimator fn;
  };
  std::vector<Job> jobs;
  std::unique_ptr<Context> ctx;  // first: destroyed after what runs on it
  std::unique_ptr<net::FlowPredictor> pred;
  std::unique_ptr<tools::AdaptedFlows> adapted;
  const std::string model_name = "model:" + fs::path(o.model).filename().string();
  if (!o.model.empty()) {
    net::PredictorOptions po;
    po.context.device = o.device;
    po.context.quiet = true;
    if (o.no_refine) po.refine = false;
    ctx = std::make_unique<Context>(po.context);
    if (counts.empty()) {
      tools::use_inference_tuning(*ctx);
      pred = std::make_unique<net::FlowPredictor>(*ctx, o.model, po);
      jobs.push_back({model_name, [&](const data::Sample& s) {
                        net::FlowPrediction p =
                            pred->predict(tools::view(s.img1), tools::view(s.img2));
                        return tools::to_flow(p.w, p.h, p.flow);
                      }});
    } else {
      adapted = std::make_unique<tools::AdaptedFlows>(*ctx, o.model, counts, o.adapt_flags, po,
                                                      o.adapt_log);
      for (int k : counts)
        jobs.push_back({fmt::format("{} adapt {}", model_name, k),
                        [&adapted, k](const data::Sample& s) { return adapted->flow(s, k); }});
    }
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
    const bool is_model = job.name.rfind("model:", 0) == 0;
    fmt::print(stderr, "{} on {} ({} pairs){}\n", job.name, o.dataset, n,
               is_model ? fmt::format(", device {}", ctx->info().name) : "");
    tools::Progress bar(n, "pairs");
    evals.push_back(data::evaluate_dataset(*ds, o.dataset, job.name, job.fn, o.max_pairs,
                                           [&](size_t done, size_t) { bar.update(done); }));
    if (adapted && is_model) {
      // The adaptation ran once for all counts: each count's own time, not the lookup's.
      const int k = counts[size_t(&job - &jobs[0])];
      data::Evaluation& e = evals.back();
      double sum = 0;
      for (auto& p : e.pairs) sum += p.seconds = adapted->seconds(p.name, k);
      e.seconds = e.pairs.empty() ? 0 : sum / double(e.pairs.size());
      for (const auto& p : e.pairs)
        if (adapted->steps_run(p.name, k) < k)
          fmt::print(stderr, "occflow: eval: {}: the adaptation stopped early at step {} of {}\n",
                     p.name, adapted->steps_run(p.name, k), k);
    }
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
      s->add_option("--adapt", o.adapt,
                    "Adapt the model to each pair alone before predicting it: N steps, or "
                    "N1,N2,... to report each count from one run (e.g. 0,50,200,1000)");
      tools::add_adapt_recipe_flags(s, o.adapt_flags);
      s->add_option("--adapt-log", o.adapt_log,
                    "Write every adaptation step's losses as JSON lines (pair, step, loss, ...)");
      return s;
    },
    run_eval);

}  // namespace

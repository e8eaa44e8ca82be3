// occflow train: the headless training run (train/trainer.h). Config from a JSON file,
// the built-in defaults (the paper's three stages) or the demo preset, overridden by flags;
// `--set path=value` reaches every field (e.g. --set stages.2.lr=2e-5).
#include <fmt/format.h>

#include <fstream>

#include "dist/communicator.h"
#include "tools/arg_parse.h"
#include "tools/commands.h"
#include "train/plot.h"
#include "train/ranks.h"
#include "train/trainer.h"

namespace {

struct Flags {
  std::string config, preset, out, device, crop, steps;
  std::vector<std::string> datasets, sets;
  std::string val;
  // Numeric flags go into the JSON only when given, whatever their value, so that the config's
  // own checks answer a flag exactly as they answer the same value in a file.
  int64_t batch = 0, threads = 0, val_interval = 0, checkpoint_interval = 0, seed = 0;
  CLI::Option *batch_opt = nullptr, *threads_opt = nullptr, *val_interval_opt = nullptr,
              *checkpoint_interval_opt = nullptr, *seed_opt = nullptr;
  bool print_config = false, resume = false, quiet = false, ablation = false;
  std::string dump_step, inject_fault;
  int dump_at = -1, stop_after = -1;
  int ranks = 1;  // data-parallel ranks as threads of this process
} f;

occ::train::DatasetRef parse_dataset(const std::string& s) {
  // kind:root[:split]
  auto a = s.find(':');
  if (a == std::string::npos)
    throw std::runtime_error("--dataset must be KIND:ROOT[:SPLIT], got " + s);
  occ::train::DatasetRef d;
  d.kind = s.substr(0, a);
  std::string rest = s.substr(a + 1);
  auto b = rest.rfind(':');
  if (b != std::string::npos && rest.find('/', b) == std::string::npos && b + 1 < rest.size()) {
    d.root = rest.substr(0, b);
    d.split = rest.substr(b + 1);
  } else {
    d.root = rest;
  }
  return d;
}

// Applies "a.b.0.c=value" to a JSON object (value parsed as JSON, else taken as a string).
void apply_set(nlohmann::json& j, const std::string& kv) {
  auto eq = kv.find('=');
  if (eq == std::string::npos) throw std::runtime_error("--set needs PATH=VALUE, got " + kv);
  std::string path = kv.substr(0, eq), val = kv.substr(eq + 1);
  nlohmann::json v;
  try {
    v = nlohmann::json::parse(val);
  } catch (...) {
    v = val;
  }
  nlohmann::json* cur = &j;
  size_t start = 0;
  while (true) {
    size_t dot = path.find('.', start);
    std::string key =
        path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    bool index = !key.empty() && key.find_first_not_of("0123456789") == std::string::npos;
    nlohmann::json* next;
    if (index) {
      size_t i = std::stoul(key);
      if (!cur->is_array() || i >= cur->size())
        throw std::runtime_error(fmt::format("--set {}: index {} out of range", path, i));
      next = &(*cur)[i];
    } else {
      if (cur->is_null()) *cur = nlohmann::json::object();  // a field the config leaves out
      if (!cur->is_object())
        throw std::runtime_error(fmt::format("--set {}: '{}' is not an object", path, key));
      next = &(*cur)[key];
    }
    if (dot == std::string::npos) {
      *next = v;
      return;
    }
    cur = next;
    start = dot + 1;
  }
}

occ::train::TrainConfig resolve() {
  using occ::train::TrainConfig;
  TrainConfig base = TrainConfig::defaults();
  nlohmann::json j = base.to_json();
  if (!f.config.empty()) {
    std::ifstream in(f.config);
    if (!in) throw std::runtime_error(f.config + ": cannot open the training config");
    nlohmann::json user;
    try {
      in >> user;
    } catch (const std::exception& e) {
      throw std::runtime_error(f.config + ": not valid JSON (" + e.what() + ")");
    }
    if (!user.is_object())
      throw std::runtime_error(f.config + ": the config must be a JSON object");
    for (auto it = user.begin(); it != user.end(); ++it) j[it.key()] = it.value();
  }
  if (!f.preset.empty()) j["model"] = f.preset;
  if (!f.datasets.empty()) {
    j["train"] = nlohmann::json::array();
    for (auto& d : f.datasets) {
      auto r = parse_dataset(d);
      j["train"].push_back(
          {{"kind", r.kind}, {"root", r.root}, {"split", r.split}, {"max_pairs", 0}});
    }
  }
  if (!f.val.empty()) {
    if (f.val == "none") {
      j["val"] = nullptr;
    } else {
      auto r = parse_dataset(f.val);
      j["val"] = {{"kind", r.kind}, {"root", r.root}, {"split", r.split}, {"max_pairs", 0}};
    }
  }
  if (!f.crop.empty()) {
    int h = 0, w = 0;
    if (!occ::tools::parse_hw(f.crop, h, w))
      throw std::runtime_error(
          fmt::format("--crop must be HxW (two integers, e.g. 320x448), got '{}'", f.crop));
    j["crop"] = {h, w};
  }
  if (f.batch_opt->count()) j["batch"] = f.batch;
  if (f.seed_opt->count()) j["seed"] = f.seed;
  if (!f.out.empty()) j["out_dir"] = f.out;
  if (!f.device.empty()) j["device"] = f.device;
  if (f.threads_opt->count()) j["loader_threads"] = f.threads;
  if (f.val_interval_opt->count()) j["val_interval"] = f.val_interval;
  if (f.checkpoint_interval_opt->count()) j["checkpoint_interval"] = f.checkpoint_interval;
  if (!f.steps.empty()) {
    std::vector<int64_t> s;
    for (const std::string& part : occ::tools::split(f.steps, ',')) {
      int64_t v = 0;
      if (!occ::tools::parse_int(part, v))
        throw std::runtime_error(fmt::format(
            "--steps '{}': '{}' is not an integer (give one step count per stage, e.g. 1000,0,0)",
            f.steps, part));
      s.push_back(v);
    }
    if (s.size() != j["stages"].size())
      throw std::runtime_error(
          fmt::format("--steps gives {} values for {} stages", s.size(), j["stages"].size()));
    for (size_t i = 0; i < s.size(); ++i) j["stages"][i]["steps"] = s[i];
  }
  for (auto& kv : f.sets) apply_set(j, kv);
  return TrainConfig::from_json(j, base);
}

// The 8 rows of the paper's Table 2: every combination of bdw, exclude_occlusion and
// inpainting (refinement + L_a), each trained with the configured stages and budget, the
// switches applied on top of each stage's own (a switch off turns it off in every stage).
int run_ablation(const occ::train::TrainConfig& base) {
  struct Row {
    bool bdw, excl, inp;
    occ::train::TrainSummary s;
  };
  std::vector<Row> rows;
  for (int m = 0; m < 8; ++m) {
    Row r{bool(m & 1), bool(m & 2), bool(m & 4), {}};
    occ::train::TrainConfig c = base;
    c.out_dir = fmt::format("{}/ablation/bdw{}-occ{}-inp{}", base.out_dir, int(r.bdw), int(r.excl),
                            int(r.inp));
    c.val_interval = c.total_steps();  // validate at the end of the budget
    for (auto& st : c.stages) {
      st.bdw = r.bdw;
      st.exclude_occlusion = st.exclude_occlusion && r.excl;
      st.refine = st.refine && r.inp;
      st.inpainting = st.inpainting && r.inp;
    }
    fmt::print(stderr, "occflow: ablation {}/8: bdw {} exclude_occlusion {} inpainting {}\n", m + 1,
               int(r.bdw), int(r.excl), int(r.inp));
    occ::train::TrainOptions o;
    o.quiet = f.quiet;
    r.s = occ::train::run_training(c, o);
    if (r.s.interrupted) return r.s.signal ? 128 + r.s.signal : 1;
    rows.push_back(r);
  }
  auto cell = [](double v) { return v < 0 ? std::string("-") : fmt::format("{:.3f}", v); };
  fmt::print(
      "\n| BDW | occlusion excluded | inpainting | EPE all | EPE noc | EPE occ "
      "|\n|---|---|---|---|---|---|\n");
  for (const auto& r : rows)
    fmt::print("| {} | {} | {} | {} | {} | {} |\n", r.bdw ? "x" : "", r.excl ? "x" : "",
               r.inp ? "x" : "", cell(r.s.last_epe), cell(r.s.last_epe_noc),
               cell(r.s.last_epe_occ));
  if (!rows.empty())
    fmt::print("zero-flow EPE of the validation set: {}\n", cell(rows[0].s.zero_epe));
  return 0;
}

int run_train() {
  occ::train::TrainConfig cfg = resolve();
  if (f.print_config) {
    fmt::print("{}\n", cfg.to_json().dump(2));
    return 0;
  }
  occ::dist::Communicator& comm = occ::dist::world();  // mpirun's ranks, or this process
  if (f.ranks > 1 && comm.distributed())
    throw std::runtime_error("--ranks and mpirun -np: choose one way to run ranks");
  if (f.ablation) {
    if (comm.distributed() || f.ranks > 1)
      throw std::runtime_error("--ablation runs on one process of one rank");
    if (cfg.val.kind.empty()) throw std::runtime_error("--ablation needs a validation set (--val)");
    return run_ablation(cfg);
  }
  occ::train::TrainOptions o;
  o.comm = &comm;
  o.resume = f.resume;
  o.dump_step_file = f.dump_step;
  o.dump_at = f.dump_at;
  o.stop_after = f.stop_after;
  o.quiet = f.quiet;
  if (!f.inject_fault.empty()) {
    int64_t at = -1;
    const std::string prefix = "device-lost@";
    if (f.inject_fault.rfind(prefix, 0) != 0 ||
        !occ::tools::parse_int(f.inject_fault.substr(prefix.size()), at) || at < 0 ||
        at > occ::train::kMaxTotalSteps)
      throw std::runtime_error(fmt::format(
          "--inject-fault '{}': expected device-lost@STEP (STEP >= 0)", f.inject_fault));
    o.inject_device_lost_at = int(at);
  }
  occ::train::TrainSummary s;
  if (f.ranks > 1) {
    // --ranks N: N ranks in this process, one thread and one device context each, one core
    // each on a CPU device.
    occ::train::run_thread_ranks_on_cores(f.ranks, [&](occ::dist::Communicator& c) {
      occ::train::TrainOptions mine = o;
      mine.comm = &c;
      occ::train::TrainSummary r = occ::train::run_training(cfg, mine);
      if (c.is_root()) s = std::move(r);
    });
  } else {
    s = occ::train::run_training(cfg, o);
  }
  try {
    occ::train::plot_log(s.log, std::filesystem::path(cfg.out_dir) / "plot");
  } catch (const std::exception& e) {
    fmt::print(stderr, "occflow: warning: no plots: {}\n", e.what());
  }
  if (s.interrupted) return s.signal ? 128 + s.signal : 0;
  if (s.best_epe >= 0)
    fmt::print("best validation EPE {:.3f} (zero-flow {:.3f}); checkpoint {}\n", s.best_epe,
               s.zero_epe, s.best_checkpoint.string());
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand("train", "Train OccInpFlow (unsupervised, three stages)");
      s->footer(occ::dist::built_with_mpi()
                    ? "Data-parallel: mpirun -np N occflow train ... (the batch is split over the "
                      "ranks; docs/TRAINING.md, \"Training on several devices\")."
                    : "Data-parallel training (mpirun -np N occflow train) needs a build with MPI: "
                      "apt-get install openmpi-bin libopenmpi-dev (scripts/setup.sh does), then "
                      "rebuild.");
      s->add_option("--config", f.config, "Training config JSON (docs/TRAINING.md)");
      s->add_option("--preset", f.preset, "Model preset: paper | lite");
      s->add_option("--dataset", f.datasets, "Training set KIND:ROOT[:SPLIT] (repeatable)");
      s->add_option("--val", f.val, "Validation set KIND:ROOT[:SPLIT], or none");
      s->add_option("--crop", f.crop, "Crop HxW (multiples of 64)");
      f.batch_opt = s->add_option("--batch", f.batch, "Batch size");
      f.seed_opt = s->add_option("--seed", f.seed, "Seed");
      s->add_option("--steps", f.steps, "Steps per stage, comma separated");
      s->add_option("--out", f.out, "Output folder (checkpoints, log, plots)");
      s->add_option("--ranks", f.ranks,
                    "Data-parallel ranks as threads of this process (the batch split over them, "
                    "as mpirun -np N): on a CPU device one core a rank, faster than one rank on "
                    "lavapipe's threads")
          ->check(CLI::Range(1, 256));
      s->add_option("--device", f.device,
                    "Vulkan device index or name substring; local-rank: one GPU a rank of a node");
      f.threads_opt = s->add_option("--loader-threads", f.threads, "Background loader threads");
      f.val_interval_opt =
          s->add_option("--val-interval", f.val_interval, "Validate every K steps (0: never)");
      f.checkpoint_interval_opt =
          s->add_option("--checkpoint-interval", f.checkpoint_interval, "Checkpoint every K steps");
      s->add_option("--set", f.sets, "Override any config field: PATH=VALUE (repeatable)");
      s->add_flag("--print-config", f.print_config, "Print the resolved config and exit");
      s->add_flag("--resume", f.resume, "Continue from OUT/checkpoints/last.safetensors");
      s->add_option("--dump-step", f.dump_step, "Write a step dump (SPEC §8) to this file");
      s->add_option("--dump-at", f.dump_at, "Global step of the dump (default: the first step run)")
          ->check(CLI::NonNegativeNumber);
      s->add_option("--stop-after", f.stop_after, "Stop (with a checkpoint) after this many steps")
          ->check(CLI::NonNegativeNumber);
      s->add_flag("--quiet", f.quiet, "No progress output");
      s->add_option("--inject-fault", f.inject_fault,
                    "Test hook: device-lost@STEP fails that step as a lost device would "
                    "(docs/RELIABILITY.md)");
      s->add_flag("--ablation", f.ablation,
                  "Train the 8 switch combinations (bdw, exclude_occlusion, inpainting) with the "
                  "configured budget each and print validation EPE as in the paper's Table 2");
      return s;
    },
    run_train);

}  // namespace

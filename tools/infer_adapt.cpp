#include "tools/infer_adapt.h"

#include <fmt/format.h>

#include <fstream>

#include "data/io_util.h"
#include "engine/io/safetensors.h"
#include "tools/arg_parse.h"
#include "tools/cli_checks.h"
#include "tools/flow_tools.h"
#include "train/signals.h"

namespace occ::tools {

void add_adapt_flags(CLI::App* s, AdaptFlags& f) {
  s->add_option("--adapt", f.steps,
                "Before predicting, up to N unsupervised steps on the input's own pairs "
                "(test-time adaptation; 0 = off)")
      ->check(CLI::Range(0, 1000000));
  add_adapt_recipe_flags(s, f);
  s->add_option("--save-adapted", f.save, "Write the adapted weights (a model file, .safetensors)");
  s->add_option("--inject-fault", f.inject_fault,
                "Test hook: nonfinite@STEP makes that adaptation step non-finite "
                "(docs/RELIABILITY.md)");
}

void add_adapt_recipe_flags(CLI::App* s, AdaptFlags& f) {
  s->add_option("--adapt-lr", f.lr, "Adaptation learning rate (default 2e-4)")
      ->check(FiniteRange(0, 1));
  s->add_option("--adapt-config", f.config,
                "JSON overlaying the adaptation recipe (train/adapt_config.h, docs/INFERENCE.md)");
  s->add_option("--adapt-seed", f.seed, "Seed of the adaptation's crops (default 1)")
      ->check(CLI::Range(int64_t(0), int64_t(INT64_MAX)));
  s->add_flag("--no-early-stop", f.no_early_stop,
              "Run all N adaptation steps (default: stop once the loss stops falling)");
}

train::AdaptConfig adapt_config(const AdaptFlags& f) {
  nlohmann::json j = nlohmann::json::object();
  if (!f.config.empty()) {
    std::ifstream in(f.config);
    if (!in) throw std::invalid_argument(f.config + ": cannot open the adaptation config");
    try {
      in >> j;
    } catch (const std::exception& e) {
      throw std::invalid_argument(f.config + ": not valid JSON (" + e.what() + ")");
    }
    if (!j.is_object())
      throw std::invalid_argument(f.config + ": the adaptation config must be a JSON object");
  }
  if (f.steps > 0) j["steps"] = f.steps;
  if (f.lr >= 0) j["lr"] = f.lr;
  if (f.seed >= 0) j["seed"] = uint64_t(f.seed);
  if (f.no_early_stop) j["early_stop"]["enabled"] = false;
  try {
    return train::AdaptConfig::from_json(j);
  } catch (const std::exception& e) {
    throw std::invalid_argument(f.config.empty() ? std::string(e.what())
                                                 : f.config + ": " + e.what());
  }
}

std::string adapt_weights_line(const train::AdaptConfig& cfg, const train::Adapter& adapter) {
  const loss::Lambdas& l = adapter.lambdas();
  const char* whose = cfg.lambdas                                      ? "the config's"
                      : adapter.model_info().metadata.count("lambdas") ? "the model's"
                                                                       : "SPEC's";
  return fmt::format("{} loss weights: photo {:g}, census {:g}, smooth {:g}", whose, l.photo,
                     l.census, l.smooth);
}

namespace {

int inject_step(const AdaptFlags& f) {
  if (f.inject_fault.empty()) return -1;
  int64_t at = -1;
  const std::string prefix = "nonfinite@";
  if (f.inject_fault.rfind(prefix, 0) != 0 ||
      !parse_int(f.inject_fault.substr(prefix.size()), at) || at < 1 || at > 1000000)
    throw std::invalid_argument(
        fmt::format("--inject-fault '{}': expected nonfinite@STEP (STEP >= 1)", f.inject_fault));
  return int(at);
}

}  // namespace

void check_adapt_flags(const AdaptFlags& f) {
  if (f.steps == 0) {
    for (const auto& [flag, set] : {std::pair<const char*, bool>{"--save-adapted", !f.save.empty()},
                                    {"--adapt-lr", f.lr >= 0},
                                    {"--adapt-config", !f.config.empty()},
                                    {"--adapt-seed", f.seed >= 0},
                                    {"--no-early-stop", f.no_early_stop},
                                    {"--inject-fault", !f.inject_fault.empty()}})
      if (set) throw std::invalid_argument(fmt::format("{} needs --adapt N", flag));
    return;
  }
  adapt_config(f);  // a bad recipe fails now, before the model and the device
  inject_step(f);
  if (!f.save.empty()) data::check_writable(f.save, "adapted model");
}

std::unique_ptr<train::Adapter> run_adaptation(Context& ctx, const std::string& model_path,
                                               std::shared_ptr<const data::Dataset> pairs,
                                               const AdaptFlags& f, train::AdaptResult* result) {
  if (f.steps == 0) return nullptr;
  const train::AdaptConfig cfg = adapt_config(f);
  train::install_stop_handlers();
  auto adapter =
      std::make_unique<train::Adapter>(ctx, read_safetensors(model_path), model_path, pairs, cfg);
  const train::AdaptCrop& crop = adapter->crop();
  if (!f.quiet)
    fmt::print(stderr, "adapting on {} pair{} for up to {} steps (lr {:g}, crop {}x{}{}{}; {})\n",
               pairs->size(), pairs->size() == 1 ? "" : "s", cfg.steps, cfg.lr, crop.w, crop.h,
               crop.whole ? ", the whole frame" : ", random crops",
               cfg.early_stop.enabled ? ", early stop" : "", adapt_weights_line(cfg, *adapter));
  Progress bar(size_t(cfg.steps), "steps");
  train::AdaptOptions opt;
  opt.inject_nonfinite_at = inject_step(f);
  opt.on_step = [&](int k, const train::StepResult& r) {
    if (!f.quiet) bar.update(size_t(k), fmt::format("loss {:.4f}", r.total));
  };
  train::AdaptResult res;
  try {
    res = adapter->run(opt);
  } catch (...) {
    if (!f.quiet) bar.finish();
    throw;
  }
  if (!f.quiet) bar.finish();
  if (result) *result = res;
  if (res.interrupted) return adapter;
  if (!f.quiet)
    fmt::print(stderr,
               "adapted {} steps in {:.1f} s{}: loss {:.4f} -> {:.4f} (means over the steps: loss "
               "{:.5f}, photo {:.5f}, census {:.5f})\n",
               res.steps, res.seconds,
               res.early_stopped ? " (early stop: the loss stopped falling)" : "", res.first_loss,
               res.last_loss, res.mean_loss, res.mean_photo, res.mean_census);
  if (!f.save.empty()) {
    adapter->save(f.save, res.steps);
    fmt::print("wrote {} (adapted model, {} steps from {})\n", f.save, res.steps, model_path);
  }
  return adapter;
}

}  // namespace occ::tools

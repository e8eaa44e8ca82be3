#pragma once
// `occflow infer --adapt N` (docs/INFERENCE.md, "Test-time adaptation"): the flags, the
// recipe they give (train/adapt_config.h), and a run of train::Adapter with a progress bar.
#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "data/dataset.h"
#include "engine/runtime/context.h"
#include "train/adapter.h"

namespace occ::tools {

struct AdaptFlags {
  int steps = 0;  // 0: no adaptation
  double lr = -1;
  std::string config, save, inject_fault;
  int64_t seed = -1;
  bool no_early_stop = false;
  bool quiet = false;
};

// --adapt N, the recipe flags and --save-adapted / --inject-fault (infer).
void add_adapt_flags(CLI::App* s, AdaptFlags& f);
// The recipe flags alone: --adapt-lr, --adapt-config, --adapt-seed, --no-early-stop.
void add_adapt_recipe_flags(CLI::App* s, AdaptFlags& f);
// The recipe: defaults, then --adapt-config, then the flags. ConfigError names a bad field.
train::AdaptConfig adapt_config(const AdaptFlags& f);
// "the model's loss weights: photo 0.1, census 0.02, smooth 0.05" (or the config's, or
// SPEC's): what an adaptation optimises, for its start line.
std::string adapt_weights_line(const train::AdaptConfig& cfg, const train::Adapter& adapter);
// Fails before any work when --save-adapted cannot be written or a flag is inconsistent.
void check_adapt_flags(const AdaptFlags& f);

// Runs the adaptation on `pairs`, printing progress and a summary on stderr, and writes
// --save-adapted. Returns null when f.steps is 0. A signal ends it with `interrupted` set
// in *result (nothing saved); a non-finite step throws train::AdaptDiverged.
std::unique_ptr<train::Adapter> run_adaptation(Context& ctx, const std::string& model_path,
                                               std::shared_ptr<const data::Dataset> pairs,
                                               const AdaptFlags& f, train::AdaptResult* result);

}  // namespace occ::tools

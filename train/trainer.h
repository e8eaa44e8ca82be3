#pragma once
// The headless training run: stages in order (each resuming the previous one's weights and
// Adam state), a background loader, a live progress line, a JSONL log, validation every K
// steps (best checkpoint kept), atomic checkpoints every K steps (last K kept), clean stop
// on SIGINT/SIGTERM, non-finite steps skipped (too many in a row stop the run), --resume
// continuing bit-identically, and an optional step dump. With a communicator of several
// ranks it is one rank of a data-parallel run: rank 0 alone writes the output folder.
#include <filesystem>
#include <optional>
#include <string>

#include "dist/communicator.h"
#include "engine/runtime/context.h"
#include "train/train_config.h"

namespace occ::train {

struct TrainOptions {
  bool resume = false;         // continue from out_dir/last.safetensors
  std::string dump_step_file;  // write a step dump (SPEC §8) ...
  int dump_at = -1;            // ... at this global step (-1: the first step run)
  int stop_after = -1;         // stop (with a checkpoint) after this many steps (tests)
  bool quiet = false;          // no progress line
  // Test hook of the fault catalogue (docs/RELIABILITY.md): before this global step runs,
  // fail as the device would with VK_ERROR_DEVICE_LOST (-1: never).
  int inject_device_lost_at = -1;
  // The ranks of a data-parallel run (null: this process alone).
  dist::Communicator* comm = nullptr;
};

struct TrainSummary {
  int steps_done = 0;        // global step reached
  bool interrupted = false;  // stopped by a signal or stop_after
  int signal = 0;
  double best_epe = -1, last_epe = -1, zero_epe = -1;
  double last_epe_noc = -1, last_epe_occ = -1;  // -1: the validation set has no masks
  std::filesystem::path last_checkpoint, best_checkpoint, log;
};

TrainSummary run_training(const TrainConfig& cfg, const TrainOptions& opt);

}  // namespace occ::train

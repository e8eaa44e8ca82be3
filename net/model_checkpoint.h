#pragma once
// OccInpFlow checkpoints (SPEC §8): the generic graph checkpoint plus the model's
// metadata: "config" (model config JSON, docs/BENCH.md schema), "preset", "step",
// "stage", "rng" (the training RNG state) and any caller extras.
#include <filesystem>
#include <map>
#include <string>

#include "engine/io/checkpoint.h"
#include "net/config.h"

namespace occ::net {

// The largest step a checkpoint may carry (a step indexes an int in the trainer).
inline constexpr int64_t kMaxCheckpointStep = 2147483647;

struct CheckpointInfo {
  ModelConfig config;
  std::map<std::string, std::string> metadata;  // everything in __metadata__
  int64_t step = 0;
  std::string stage;
};

void save_model_checkpoint(const std::filesystem::path& path, Graph& g, const ModelConfig& cfg,
                           std::map<std::string, std::string> extra, bool with_optimizer = true);
// Reads only the header metadata and the config (fast; no tensor is uploaded). Throws
// FileError naming the file when it is unreadable or holds no valid model config.
CheckpointInfo read_checkpoint_info(const std::filesystem::path& path);
// The same from a file already read (`path` names it in errors).
CheckpointInfo checkpoint_info(const StFile& file, const std::filesystem::path& path);
// Loads the weights (and optimizer state) into a graph built for the same config.
CheckpointInfo load_model_checkpoint(const std::filesystem::path& path, Graph& g,
                                     bool with_optimizer = true);

}  // namespace occ::net

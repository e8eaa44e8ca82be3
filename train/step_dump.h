#pragma once
// Step dumps (SPEC §8): one training step's inputs, outputs, masks, loss terms and every
// parameter's gradient in one safetensors file, with the configuration and switches in
// __metadata__; the checkpoint the step used is written beside it.
#include <filesystem>

#include "data/loader.h"
#include "train/step_graph.h"
#include "train/train_config.h"

namespace occ::train {

// <dump>.checkpoint.safetensors: the weights (and Adam state) before the dumped step.
std::filesystem::path dump_checkpoint_path(const std::filesystem::path& dump);

// Called right after the step ran (gradients are those of the pre-update weights).
void write_step_dump(const std::filesystem::path& path, StepGraph& sg, const data::TrainBatch& b,
                     const TrainConfig& cfg, const StageConfig& stage, int step);

}  // namespace occ::train

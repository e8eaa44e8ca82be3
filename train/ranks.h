#pragma once
// What a data-parallel run's ranks settle at start-up (docs/TRAINING.md, "Training on
// several devices"): the same configuration, a device each, a share of the cores.
#include <string>

#include "dist/communicator.h"
#include "train/train_config.h"

namespace occ::train {

// Collective: an error naming the fields where this rank's configuration differs from rank
// 0's (empty when it does not). `device` may differ: each rank opens its own.
std::string config_mismatch(dist::Communicator& comm, const TrainConfig& cfg);

// The device selector of this rank: `local-rank` picks the node's GPUs one a rank (the
// local rank modulo their number) or, on a node without GPUs, the default device (all
// ranks share lavapipe); anything else is the selector itself (ContextOptions::device).
std::string device_for_rank(const std::string& device, const dist::Communicator& comm);

// On a CPU driver the ranks of a node share its cores: LP_NUM_THREADS (lavapipe's thread
// count) becomes cores / local ranks unless the user set it. Before any Vulkan instance.
void share_cores(const dist::Communicator& comm);

// A warning when mpirun would kill the ranks before they can write the final checkpoint
// of a stop (Open MPI's odls_base_sigkill_timeout, 1 s by default); empty when fine.
std::string stop_timeout_warning();

}  // namespace occ::train

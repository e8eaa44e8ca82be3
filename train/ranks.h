#pragma once
// What a data-parallel run's ranks settle at start-up (docs/TRAINING.md, "Training on
// several devices"): the same configuration, a device each, a share of the cores.
#include <functional>
#include <string>

#include "dist/agreement.h"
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
// count) becomes cores / local ranks, or 0 (no worker threads) where that is one core,
// unless the user set it. Before any Vulkan instance.
void share_cores(const dist::Communicator& comm);
void share_cores(int ranks_on_node);

// Runs body on n ranks as threads of this process (dist::run_thread_ranks), after giving
// each its share of the cores (share_cores) and settling lavapipe's environment once,
// before any rank's thread opens a device. `occflow train --ranks N`, `bench train --ranks N`.
void run_thread_ranks_on_cores(int n, const std::function<void(dist::Communicator&)>& body);

// A warning when mpirun would kill the ranks before they can write the final checkpoint
// of a stop (Open MPI's odls_base_sigkill_timeout, 1 s by default); empty when fine.
std::string stop_timeout_warning();

// For one rank training on a CPU device (`device_type` "cpu"), with a global batch that
// `cores` ranks split evenly: how to train on one rank a core instead (`--ranks`,
// docs/TRAINING.md); empty otherwise.
std::string rank_layout_hint(const std::string& device_type, int batch, unsigned cores);

// Runs `body` on every rank; in a data-parallel run the ranks then agree (an error on any
// rank is thrown on all, naming it). One process: the error propagates as it is.
template <class F>
void on_every_rank(dist::Communicator& comm, F&& body) {
  std::string err;
  try {
    body();
  } catch (const std::exception& e) {
    if (!comm.distributed()) throw;
    err = e.what();
  }
  dist::agree(comm, err);
}

// What the ranks settle before each step: whether to stop (any rank's signal) and which
// ranks failed to load their part of the batch.
struct StepControl {
  bool stop = false;
  int signal = 0;
  std::string errors;  // "rank R: message" lines; empty when none failed
};

// Collective, before each step: this rank's stop request and signal, and its error loading
// its part of the batch (empty: none). One process: its own values.
StepControl exchange_control(dist::Communicator& comm, bool stop, int signal,
                             const std::string& error);

}  // namespace occ::train

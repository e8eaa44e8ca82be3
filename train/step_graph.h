#pragma once
// One stage's training step as a static graph: model forward on the jittered pair, the
// unsupervised losses on the un-jittered crops and raw windows, backward, Adam. Built
// once per stage (its switches change the graph), replayed every step.
#include <memory>
#include <string>
#include <vector>

#include "data/loader.h"
#include "dist/communicator.h"
#include "engine/graph/graph.h"
#include "loss/unsupervised.h"
#include "net/model.h"
#include "train/batch_sums.h"
#include "train/train_config.h"

namespace occ::train {

struct StepResult {
  float photo = 0, census = 0, inpaint = 0, smooth = 0, total = 0;
  float multiscale = 0;     // the multi-scale sum before its weight (0: off)
  float out_of_frame = -1;  // fraction of BDW samples outside the raw frame; -1: bdw off
  bool finite = true;       // loss and every gradient finite (else the update was skipped)
  double grad_norm = 0;
  // Data-parallel only: this step's time and bytes sent in collectives.
  double comm_ms = 0;
  uint64_t comm_bytes = 0;
};

class StepGraph {
 public:
  // comm: the ranks of a data-parallel run (null: this process alone).
  StepGraph(Context& ctx, const TrainConfig& cfg, const StageConfig& stage, int raw_h, int raw_w,
            dist::Communicator* comm = nullptr);
  Graph& graph() { return *g_; }
  const net::OccInpFlow& model() const { return model_; }
  const StageConfig& stage() const { return stage_; }
  void upload(const data::TrainBatch& b);
  StepResult run(float lr);
  // The tensors a step dump needs, by graph name: "flow", "occ", "loss.*".
  std::vector<float> read(const std::string& name) const { return g_->read(name); }

 private:
  StepResult run_distributed();

  TrainConfig cfg_;
  StageConfig stage_;
  std::unique_ptr<dist::Communicator> own_comm_;
  dist::Communicator& comm_;
  BatchSumTensors sums_;
  net::OccInpFlow model_;
  std::unique_ptr<Graph> g_;
  int n_, h_, w_, rh_, rw_;
  bool has_inpaint_ = false, has_multiscale_ = false;
  bool has_in_frame_ = false;
  // The gradients on the host for the ranks' sum, kept from step to step: a fresh vector
  // of megabytes each step paid its page faults every time (docs/BENCH.md).
  std::vector<float> host_grads_;
};

// Copies parameters and Adam moments (and the Adam step) by name between graphs.
void copy_training_state(Graph& from, Graph& to);
// Gives every rank the root's parameters, Adam moments and Adam step.
void broadcast_training_state(dist::Communicator& comm, Graph& g);

}  // namespace occ::train

#pragma once
// The loss over the global batch of a data-parallel step (docs/TRAINING.md, "Training on
// several devices"). SPEC §5 normalises each term over the whole batch:
// sum(w e) / (sum w + 1e-6) per direction. With the batch split across ranks, every rank's
// forward pass yields its own sums; exchange_batch_sums, run between the forward and the
// backward pass, adds them (in rank order, in double) and writes the global normalisers
// back into each term's `norm`, so each rank's backward computes its share of the global
// gradient and the shares add up to it exactly. The mean terms (smoothness) are scaled by
// the rank's share of the batch when the graph is built (loss::unsupervised_loss).
#include <string>
#include <vector>

#include "dist/communicator.h"
#include "engine/graph/graph.h"
#include "loss/unsupervised.h"

namespace occ::train {

// The kept tensors of one step graph that the exchange reads and writes.
struct BatchSumTensors {
  std::vector<std::string> norms;  // every normalised term's [4] norm: photo, census, L_a...
  // norms[multiscale_from..] are the multi-scale term's: a photometric and a census norm a
  // level (loss::LossTerms::multiscale_norms_from).
  size_t multiscale_from = 0;
  std::string smooth;    // [1] this rank's smoothness (a mean over its samples)
  std::string in_frame;  // [1] the in-frame fraction (empty: bdw off)
};

// The step's loss values over the global batch (what one process on it would log).
struct GlobalLoss {
  double photo = 0, census = 0, smooth = 0, inpaint = 0, total = 0;
  double multiscale = 0;  // the multi-scale sum before lambdas.multiscale (0: off)
  double in_frame = -1;   // -1: bdw off
};

GlobalLoss exchange_batch_sums(dist::Communicator& comm, Graph& g, const BatchSumTensors& t,
                               const loss::Lambdas& lambdas);

}  // namespace occ::train

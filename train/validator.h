#pragma once
// Validation during training: net::FlowPredictor (padding to multiples of 64 and the crop
// back on the device) with its weights copied from the training graph, EPE all / noc / occ
// over the set with the zero-flow EPE beside it (SPEC §7).
#include <memory>

#include "data/dataset.h"
#include "data/metrics.h"
#include "engine/graph/graph.h"
#include "net/inference.h"
#include "net/model.h"

namespace occ::train {

struct ValidationResult {
  data::FlowMetrics metrics, zero;
  size_t pairs = 0;
  double seconds = 0;
};

class Validator {
 public:
  Validator(Context& ctx, const net::ModelConfig& cfg, std::shared_ptr<const data::Dataset> ds,
            float alpha1, float alpha2);
  // The weights of `trained` (copied now); refine: whether the refinement block runs (as in
  // the stage being trained).
  ValidationResult run(const Graph& trained, bool refine);
  // The forward flow of one pair at its size, with the weights of the last run().
  data::FlowField predict(const data::Image& a, const data::Image& b);

 private:
  std::shared_ptr<const data::Dataset> ds_;
  net::FlowPredictor predictor_;
};

}  // namespace occ::train

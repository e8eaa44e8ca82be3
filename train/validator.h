#pragma once
// Validation during training: a forward-only graph of the same model at the validation
// pairs' (padded) size, weights copied from the training graph, EPE all / noc / occ over
// the set with the zero-flow EPE beside it (SPEC §7).
#include <memory>

#include "data/dataset.h"
#include "data/metrics.h"
#include "engine/graph.h"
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
  // refine: whether the refinement block runs (as in the stage being trained).
  ValidationResult run(Graph& trained, bool refine);
  // Predicts the forward flow of one pair at its size (padding to a multiple of 64 by
  // replicating the border, then cropping back).
  data::FlowField predict(const data::Image& a, const data::Image& b);

 private:
  void build(int h, int w, bool refine);
  Context& ctx_;
  net::ModelConfig cfg_;
  std::shared_ptr<const data::Dataset> ds_;
  float a1_, a2_;
  std::unique_ptr<Graph> g_;
  int gh_ = 0, gw_ = 0;
  bool grefine_ = false;
  int64_t generation_ = 0;
};

// Replicate-pads a CHW image to ph x pw (right and bottom).
std::vector<float> pad_replicate(const data::Image& img, int ph, int pw);

}  // namespace occ::train

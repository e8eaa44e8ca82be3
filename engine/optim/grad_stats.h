#pragma once
// The gradient statistics of a training step, on the device: the sum of squares of every
// gradient and a flag that is 1 when all of them (and so the loss) are finite. Two
// dispatches (per-workgroup partial sums, then one fixed-order sum: deterministic, each
// invocation far under lavapipe's loop limit). Adam reads the flag to skip a bad step.
// Shaders: grad_stats_partial.comp, grad_stats_final.comp.
#include <cstdint>

#include "engine/runtime/arena.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::optim {

class GradStats {
 public:
  // For a gradient buffer of `floats` elements; its two small tensors come from `arena`.
  GradStats(Arena& arena, uint64_t floats);

  // Records the statistics of `grads` (floats elements, contiguous).
  void record(Recorder& rec, const Tensor& grads) const;

  // [sum of squares, finite flag] after the recorded work ran.
  const Tensor& stats() const { return stats_; }
  bool finite(Context& ctx) const;
  double norm(Context& ctx) const;

 private:
  uint64_t floats_;
  uint32_t groups_;
  Tensor partial_, stats_;
};

}  // namespace occ::optim

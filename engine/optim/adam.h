#pragma once
// Adam with decoupled weight decay (PyTorch's AdamW order) over one whole parameter
// buffer, in one dispatch (adam.comp). The command buffer is recorded once: each step's
// learning rate and bias corrections come from a host-visible control block that
// begin_step() writes, and the kernel skips the update when the learning rate is 0 or the
// gradient statistics (GradStats) flagged a non-finite gradient.
#include <cstdint>
#include <memory>

#include "engine/runtime/buffer.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::optim {

struct AdamConfig {
  float beta1 = 0.9f, beta2 = 0.999f, eps = 1e-8f, weight_decay = 0.0f;
};

class Adam {
 public:
  // The moments of `floats` parameters (zeroed) and the control block.
  Adam(Context& ctx, const AdamConfig& cfg, uint64_t floats);

  // Views of the moments with a parameter's offset (bytes) and shape.
  Tensor m(uint64_t offset, Shape s) const { return Tensor(m_.get(), offset, s); }
  Tensor v(uint64_t offset, Shape s) const { return Tensor(v_.get(), offset, s); }

  // Records the update of `params` by `grads` (both `floats` contiguous elements); `stats`
  // is GradStats::stats() of the same step.
  void record(Recorder& rec, const Tensor& params, const Tensor& grads, const Tensor& stats) const;

  // Before running a step: its learning rate (0 skips the update).
  void begin_step(float lr);
  // After it ran: whether the update was applied (advances the step count).
  void end_step(bool applied) {
    if (applied && lr_ > 0) ++t_;
  }
  uint64_t step() const { return t_; }
  void set_step(uint64_t t) { t_ = t; }

 private:
  AdamConfig cfg_;
  uint64_t floats_;
  std::unique_ptr<Buffer> m_, v_, control_;
  float lr_ = 0;
  uint64_t t_ = 0;
};

}  // namespace occ::optim

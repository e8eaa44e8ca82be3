#include "engine/optim/adam.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/transfer.h"

namespace occ::optim {

Adam::Adam(Context& ctx, const AdamConfig& cfg, uint64_t floats) : cfg_(cfg), floats_(floats) {
  if (floats % 4 != 0)  // adam.comp takes 4 elements an invocation (Graph aligns each to 256 B)
    throw std::invalid_argument("Adam: the parameter count must be a multiple of 4");
  m_ = std::make_unique<Buffer>(ctx, 4 * floats, MemoryKind::Device, "adam.m");
  v_ = std::make_unique<Buffer>(ctx, 4 * floats, MemoryKind::Device, "adam.v");
  zero_buffer(ctx, *m_);
  zero_buffer(ctx, *v_);
  control_ = std::make_unique<Buffer>(ctx, 64, MemoryKind::Host, "optimizer control");
  std::memset(control_->mapped(), 0, 64);
}

void Adam::record(Recorder& rec, const Tensor& params, const Tensor& grads,
                  const Tensor& stats) const {
  Context& ctx = rec.context();
  const Tensor control(control_.get(), 0, Shape{1, 1, 1, 16});
  const Tensor m(m_.get(), 0, grads.shape()), v(v_.get(), 0, grads.shape());
  for (const Tensor* t : {&params, &grads})
    if (t->offset() != 0 || uint64_t(t->numel()) != floats_)
      throw std::invalid_argument("Adam::record needs whole parameter and gradient buffers");
  struct {
    uint32_t n4, s_off;
  } pc{uint32_t(floats_ / 4), bind_offset(ctx, stats)};
  // Bindings 3-6 read what 0-2 write (adam.comp: 4 elements an invocation).
  rec.dispatch(ctx.kernels().get(engine_shaders()["adam"], 9, {}, 0b111111000),
               {out(params), out(m), out(v), in_texels4(params), in_texels4(m), in_texels4(v),
                in_texels4(grads), in_texels(stats), in_texels4(control)},
               pc, ops::groups(floats_ / 4, 64));
}

void Adam::begin_step(float lr) {
  lr_ = lr;
  const uint64_t t = t_ + 1;
  const double bc1 = 1.0 - std::pow(double(cfg_.beta1), double(t));
  const double bc2 = 1.0 - std::pow(double(cfg_.beta2), double(t));
  float c[16] = {};
  c[0] = lr;
  c[1] = cfg_.beta1;
  c[2] = cfg_.beta2;
  c[3] = cfg_.eps;
  c[4] = cfg_.weight_decay;
  c[5] = float(double(lr) / bc1);  // step size
  c[6] = float(std::sqrt(bc2));
  c[7] = lr > 0 ? 1.0f : 0.0f;
  std::memcpy(control_->mapped(), c, sizeof c);
}

}  // namespace occ::optim

#include "engine/ops/fma_peak.h"

#include "engine/ops/op_util.h"

namespace occ::ops {

void fma_peak(Recorder& rec, const Tensor& y, const FmaPeak& p) {
  const char* op = "fma_peak";
  require(y.defined() && y.contiguous(), op, "output must be a contiguous tensor");
  require(p.iterations >= 1 && p.iterations < 65535, op,
          "iterations must be in 1..65534 (lavapipe's loop limit)");
  require(p.chains >= 1 && p.chains <= FmaPeak::kMaxChains, op, "chains must be in 1..32");
  if (y.numel() == 0) return;
  Context& ctx = rec.context();
  struct {
    uint32_t y_off, count, iterations;
    float a, b, seed_step;
  } pc{bind_offset(ctx, y), uint32_t(y.numel()), uint32_t(p.iterations), p.a, p.b, p.seed_step};
  const Kernel& k =
      ctx.kernels().get(engine_shaders()["fma_peak"], 1, {p.chains, FmaPeak::kUnroll});
  rec.dispatch(k, {out(y)}, pc, groups(uint64_t(y.numel()), 64));
  rec.add_flops(2.0 * p.multiply_adds(y.numel()));
}

}  // namespace occ::ops

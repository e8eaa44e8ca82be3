#include "engine/ops/pool.h"

#include <fmt/format.h>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

constexpr uint32_t kPer = 8;  // pixels per invocation: PER in the shaders

struct PoolPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t c, wi, hi, ho, wo;
};

void check(const char* op, Shape in, Shape out) {
  require(in.h >= 2 && in.w >= 2, op, fmt::format("input {} smaller than 2 x 2", in.str()));
  require(out == avgpool2x2_shape(in), op,
          fmt::format("output {} != floor-half of input {}", out.str(), in.str()));
  require(int64_t(in.n) * in.c <= 65535, op, "more than 65,535 planes (n * c)");
}

PoolPC make_pc(Context& ctx, const Tensor& a, const Tensor& b, Shape in, Shape out) {
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b);
  return {va.off,         va.cs,          va.ns,          vb.off,          vb.cs,          vb.ns,
          uint32_t(in.c), uint32_t(in.w), uint32_t(in.h), uint32_t(out.h), uint32_t(out.w)};
}

}  // namespace

void avgpool2x2(Recorder& rec, const Tensor& x, const Tensor& y) {
  check("avgpool2x2", x.shape(), y.shape());
  Context& ctx = rec.context();
  PoolPC pc = make_pc(ctx, x, y, x.shape(), y.shape());
  const Kernel& k = ctx.kernels().get(engine_shaders()["avgpool_forward"], 2);
  FoldedGroups fg = folded_groups(uint64_t(y.h()) * ((y.w() + kPer - 1) / kPer), 256);
  rec.dispatch(k, {in(x), out(y)}, pc, fg.x, uint32_t(y.n() * y.c()), fg.z);
}

void avgpool2x2_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate) {
  check("avgpool2x2_backward", dx.shape(), dy.shape());
  Context& ctx = rec.context();
  PoolPC pc = make_pc(ctx, dy, dx, dx.shape(), dy.shape());
  const Kernel& k =
      ctx.kernels().get(engine_shaders()["avgpool_backward"], 2, {accumulate ? 1 : 0});
  FoldedGroups fg = folded_groups(uint64_t(dx.h()) * ((dx.w() + kPer - 1) / kPer), 256);
  rec.dispatch(k, {in(dy), out(dx)}, pc, fg.x, uint32_t(dx.n() * dx.c()), fg.z);
}

}  // namespace occ::ops

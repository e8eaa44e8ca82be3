#include "engine/ops/warp.h"

#include <fmt/format.h>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

constexpr int kForwardChannels = 8;  // channels per invocation in warp_forward.comp
constexpr int kAbsmaxChunk = 64;     // elements per invocation in warp_grad_absmax.comp

struct ForwardPC {
  uint32_t x_off, x_cs, x_ns, v_off, v_cs, v_ns, p_off;
  uint32_t y_off, y_cs, y_ns, m_off, m_ns;
  uint32_t c, h, w, xh, xw;
};

struct BackwardPC {
  uint32_t g_off, g_cs, g_ns, x_off, x_cs, x_ns, v_off, v_cs, v_ns, p_off;
  uint32_t dv_off, dv_cs, dv_ns, acc_off;
  uint32_t n, c, h, w, xh, xw;
  int32_t log2_hw;
  uint32_t acc_dv;
};

struct AbsmaxPC {
  uint32_t g_off, g_cs, g_ns, acc_off, c, hw;
};

struct ResolvePC {
  uint32_t acc_off, dx_off, dx_cs, dx_ns, n, c, xhw;
  int32_t log2_hw;
  uint32_t accumulate;
};

int ceil_log2(int64_t v) {
  int l = 0;
  while ((int64_t(1) << l) < v) ++l;
  return l;
}

void check_flow(const char* op, const Tensor& x, const Tensor& flow) {
  require(x.defined() && flow.defined(), op, "x and flow must be defined");
  require(flow.c() == 2 && flow.n() == x.n(), op,
          fmt::format("flow {} must be N x 2 x H x W with N = {}", flow.shape().str(), x.n()));
}

Shape out_shape(const Tensor& x, const Tensor& flow) {
  return {x.n(), x.c(), flow.h(), flow.w()};
}

void check_p0(const char* op, const Tensor& p0, int n) {
  require(p0.defined() && p0.contiguous() && p0.numel() == 2 * int64_t(n), op,
          fmt::format("p0 {} must hold 2 contiguous floats (x, y) per sample ({} samples)",
                      p0.shape().str(), n));
}

void launch_forward(Recorder& rec, const char* op, const Tensor& x, const Tensor& flow,
                    const Tensor* p0, const Tensor& y, const Tensor& mask) {
  check_flow(op, x, flow);
  const Shape ys = out_shape(x, flow);
  require(y.shape() == ys, op, fmt::format("output {} != expected {}", y.shape().str(), ys.str()));
  if (p0) check_p0(op, *p0, x.n());
  const bool has_mask = mask.defined();
  if (has_mask)
    require(mask.shape() == Shape{x.n(), 1, flow.h(), flow.w()}, op,
            fmt::format("mask {} must be N x 1 x H x W", mask.shape().str()));
  Context& ctx = rec.context();
  const Tensor& tp = p0 ? *p0 : flow;
  const Tensor& tm = has_mask ? mask : y;
  auto vx = view_pc(ctx, x), vv = view_pc(ctx, flow), vp = view_pc(ctx, tp);
  auto vy = view_pc(ctx, y), vm = view_pc(ctx, tm);
  ForwardPC pc{vx.off,
               vx.cs,
               vx.ns,
               vv.off,
               vv.cs,
               vv.ns,
               vp.off,
               vy.off,
               vy.cs,
               vy.ns,
               vm.off,
               vm.ns,
               uint32_t(x.c()),
               uint32_t(flow.h()),
               uint32_t(flow.w()),
               uint32_t(x.h()),
               uint32_t(x.w())};
  const Kernel& k = ctx.kernels().get(engine_shaders()["warp_forward"], 5,
                                      {p0 ? 1 : 0, has_mask ? 1 : 0, kForwardChannels}, 0b00111);
  rec.dispatch(k, {in_texels(x), in_texels(flow), in_texels(tp), out(y), out(tm)}, pc,
               groups(uint64_t(flow.h()) * flow.w(), 64),
               uint32_t((x.c() + kForwardChannels - 1) / kForwardChannels), uint32_t(x.n()));
}

void launch_backward(Recorder& rec, const char* op, const Tensor& dy, const Tensor& x,
                     const Tensor& flow, const Tensor* p0, const Tensor& dx, const Tensor& dflow,
                     bool accumulate_dx, bool accumulate_dflow, const Tensor& scratch) {
  check_flow(op, x, flow);
  const Shape ys = out_shape(x, flow);
  require(dy.shape() == ys, op,
          fmt::format("gradient {} != expected {}", dy.shape().str(), ys.str()));
  if (p0) check_p0(op, *p0, x.n());
  require(!dx.defined() || dx.shape() == x.shape(), op,
          fmt::format("dx {} != x {}", dx.shape().str(), x.shape().str()));
  require(!dflow.defined() || dflow.shape() == flow.shape(), op,
          fmt::format("dflow {} != flow {}", dflow.shape().str(), flow.shape().str()));
  const bool want_dx = dx.defined(), want_dv = dflow.defined();
  if (!want_dx && !want_dv) return;
  const int64_t need = warp_backward_scratch_elems(x.shape());
  if (want_dx)
    require(
        scratch.defined() && scratch.contiguous() && scratch.numel() >= need, op,
        fmt::format("the gradient by x needs a contiguous scratch tensor of >= {} elements", need));
  Context& ctx = rec.context();
  const Tensor& tp = p0 ? *p0 : flow;
  const Tensor& tdv = want_dv ? dflow : flow;   // never written when !want_dv
  const Tensor& tacc = want_dx ? scratch : dy;  // never touched when !want_dx
  const int log2_hw = ceil_log2(int64_t(flow.h()) * flow.w());
  const uint32_t n = uint32_t(x.n()), c = uint32_t(x.c());
  auto vg = view_pc(ctx, dy), vacc = view_pc(ctx, tacc);

  if (want_dx) {
    rec.fill(scratch, 0.0f);
    AbsmaxPC apc{vg.off, vg.cs, vg.ns, vacc.off, c, uint32_t(dy.shape().hw())};
    const Kernel& ka = ctx.kernels().get(engine_shaders()["warp_grad_absmax"], 2, {kAbsmaxChunk});
    rec.dispatch(ka, {in(dy), out(scratch)}, apc,
                 groups((uint64_t(dy.shape().hw()) + kAbsmaxChunk - 1) / kAbsmaxChunk, 64), c, n);
  }

  auto vx = view_pc(ctx, x), vv = view_pc(ctx, flow), vp = view_pc(ctx, tp);
  auto vdv = view_pc(ctx, tdv);
  BackwardPC pc{vg.off,
                vg.cs,
                vg.ns,
                vx.off,
                vx.cs,
                vx.ns,
                vv.off,
                vv.cs,
                vv.ns,
                vp.off,
                vdv.off,
                vdv.cs,
                vdv.ns,
                vacc.off,
                n,
                c,
                uint32_t(flow.h()),
                uint32_t(flow.w()),
                uint32_t(x.h()),
                uint32_t(x.w()),
                log2_hw,
                accumulate_dflow ? 1u : 0u};
  const Kernel& kb = ctx.kernels().get(engine_shaders()["warp_backward"], 6,
                                       {p0 ? 1 : 0, want_dv ? 1 : 0, want_dx ? 1 : 0}, 0b001111);
  rec.dispatch(kb,
               {in_texels(dy), in_texels(x), in_texels(flow), in_texels(tp), Access{tdv, want_dv},
                Access{tacc, want_dx}},
               pc, groups(uint64_t(flow.h()) * flow.w(), 64), 1, n);

  if (want_dx) {
    auto vdx = view_pc(ctx, dx);
    ResolvePC rpc{vacc.off,
                  vdx.off,
                  vdx.cs,
                  vdx.ns,
                  n,
                  c,
                  uint32_t(x.shape().hw()),
                  log2_hw,
                  accumulate_dx ? 1u : 0u};
    const Kernel& kr = ctx.kernels().get(engine_shaders()["warp_grad_resolve"], 2);
    rec.dispatch(kr, {in(scratch), out(dx)}, rpc, groups(uint64_t(x.numel()), 256));
  }
}

}  // namespace

int64_t warp_backward_scratch_elems(const Shape& x) {
  return int64_t(x.n) * x.c + 2 * x.numel();
}

void warp_forward(Recorder& rec, const Tensor& x, const Tensor& flow, const Tensor& y) {
  const char* op = "warp_forward";
  check_flow(op, x, flow);
  require(flow.h() == x.h() && flow.w() == x.w(), op,
          fmt::format("flow {} and x {} differ in size", flow.shape().str(), x.shape().str()));
  launch_forward(rec, op, x, flow, nullptr, y, Tensor());
}

void warp_backward(Recorder& rec, const Tensor& dy, const Tensor& x, const Tensor& flow,
                   const Tensor& dx, const Tensor& dflow, bool accumulate_dx, bool accumulate_dflow,
                   const Tensor& scratch) {
  const char* op = "warp_backward";
  check_flow(op, x, flow);
  require(flow.h() == x.h() && flow.w() == x.w(), op,
          fmt::format("flow {} and x {} differ in size", flow.shape().str(), x.shape().str()));
  launch_backward(rec, op, dy, x, flow, nullptr, dx, dflow, accumulate_dx, accumulate_dflow,
                  scratch);
}

void warp_window_forward(Recorder& rec, const Tensor& xraw, const Tensor& flow, const Tensor& p0,
                         const Tensor& y, const Tensor& mask) {
  launch_forward(rec, "warp_window_forward", xraw, flow, &p0, y, mask);
}

void warp_window_backward(Recorder& rec, const Tensor& dy, const Tensor& xraw, const Tensor& flow,
                          const Tensor& p0, const Tensor& dflow, bool accumulate) {
  launch_backward(rec, "warp_window_backward", dy, xraw, flow, &p0, Tensor(), dflow, false,
                  accumulate, Tensor());
}

}  // namespace occ::ops

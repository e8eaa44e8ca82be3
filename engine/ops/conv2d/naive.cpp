// The plain conv kernels (conv2d_naive_forward.comp, _grad_input.comp, _grad_weight.comp):
// one output element an invocation, any device, any shape; and the fixed-order sum of
// grad-weight's partials that the packed path shares.
#include <fmt/format.h>

#include "engine/ops/conv2d/internal.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops::conv2d_detail {

void naive_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                   const Tensor& y, const Conv2dParams& p) {
  Context& ctx = rec.context();
  const int cout = w.n();
  const Shape ys = y.shape();
  auto vx = view_pc(ctx, x), vy = view_pc(ctx, y);
  struct {
    uint32_t x_off, x_cs, x_ns, y_off, y_cs, y_ns, w_off, b_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu;
  } pc{vx.off,
       vx.cs,
       vx.ns,
       vy.off,
       vy.cs,
       vy.ns,
       bind_offset(ctx, w),
       bind_offset(ctx, b),
       uint32_t(x.n()),
       uint32_t(x.c()),
       uint32_t(x.h()),
       uint32_t(x.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_naive_forward"], 4);
  rec.dispatch(k, {in(x), in(w), in(b), out(y)}, pc, groups(uint64_t(ys.numel()), 64));
}

void naive_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                      const Tensor& dx, const Conv2dParams& p, bool accumulate) {
  Context& ctx = rec.context();
  const int cout = w.n();
  const Shape ys = dy.shape();
  const Tensor& yy = p.lrelu ? y : dy;
  auto vg = view_pc(ctx, dy), vy = view_pc(ctx, yy), vx = view_pc(ctx, dx);
  struct {
    uint32_t dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, dx_off, dx_cs, dx_ns, w_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu, accumulate;
  } pc{vg.off,
       vg.cs,
       vg.ns,
       vy.off,
       vy.cs,
       vy.ns,
       vx.off,
       vx.cs,
       vx.ns,
       bind_offset(ctx, w),
       uint32_t(dx.n()),
       uint32_t(dx.c()),
       uint32_t(dx.h()),
       uint32_t(dx.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u,
       accumulate ? 1u : 0u};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_naive_grad_input"], 4);
  rec.dispatch(k, {in(dy), in(yy), in(w), out(dx)}, pc, groups(uint64_t(dx.numel()), 64));
}

void naive_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                       const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                       const Tensor& scratch) {
  Context& ctx = rec.context();
  const int cout = dw.n();
  const Shape ys = dy.shape();
  const Tensor& yy = p.lrelu ? y : dy;
  const uint32_t nw = uint32_t(dw.numel()), ne = nw + uint32_t(cout), nc = n_chunks(ys);
  Tensor part = scratch.reshaped(Shape{1, 1, 1, int(scratch.numel())});
  auto vg = view_pc(ctx, dy), vy = view_pc(ctx, yy), vx = view_pc(ctx, x);
  struct {
    uint32_t dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, x_off, x_cs, x_ns, p_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu, chunk_px;
  } pc{vg.off,
       vg.cs,
       vg.ns,
       vy.off,
       vy.cs,
       vy.ns,
       vx.off,
       vx.cs,
       vx.ns,
       bind_offset(ctx, part),
       uint32_t(x.n()),
       uint32_t(x.c()),
       uint32_t(x.h()),
       uint32_t(x.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u,
       kChunkPx};
  const Kernel& k1 = ctx.kernels().get(engine_shaders()["conv2d_naive_grad_weight"], 4);
  rec.dispatch(k1, {in(dy), in(yy), in(x), out(part)}, pc, groups(ne, 64), nc);
  reduce_partials(rec, part, dw, db, nw, ne, nc, accumulate);
}

void reduce_partials(Recorder& rec, const Tensor& part, const Tensor& dw, const Tensor& db,
                     uint32_t nw, uint32_t ne, uint32_t nc, bool accumulate, uint32_t taps) {
  Context& ctx = rec.context();
  struct {
    uint32_t p_off, dw_off, db_off, n_w, n_entries, n_chunks, accumulate, taps, centre;
  } pc{bind_offset(ctx, part),
       bind_offset(ctx, dw),
       bind_offset(ctx, db),
       nw,
       ne,
       nc,
       accumulate ? 1u : 0u,
       taps,
       (taps - 1) / 2};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_reduce_partials"], 3);
  rec.dispatch(k, {in(part), out(dw), out(db)}, pc, groups(uint64_t(nw) * taps + (ne - nw), 64));
}

}  // namespace occ::ops::conv2d_detail

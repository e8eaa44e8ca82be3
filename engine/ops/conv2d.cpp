#include "engine/ops/conv2d.h"

#include <fmt/format.h>

#include "engine/kernel.h"
#include "engine/ops/op_util.h"

namespace occ::ops {
namespace {

constexpr uint32_t kChunkPx = 4096;  // pixels per grad-weight partial sum (< 60,000 loops)

void check_params(const char* op, const Conv2dParams& p) {
  require(p.k >= 1 && p.k % 2 == 1, op, fmt::format("kernel size {} must be odd", p.k));
  require(p.stride == 1 || p.stride == 2, op, fmt::format("stride {} must be 1 or 2", p.stride));
  require(p.dilation >= 1, op, fmt::format("dilation {} must be >= 1", p.dilation));
}

void check_weights(const char* op, const Tensor& w, const Tensor& b, int cin, int cout,
                   const Conv2dParams& p) {
  require(w.shape() == Shape{cout, cin, p.k, p.k} && w.contiguous(), op,
          fmt::format("weights {} must be contiguous {}x{}x{}x{}", w.shape().str(), cout, cin, p.k,
                      p.k));
  if (b.defined())
    require(b.numel() == cout && b.contiguous(), op,
            fmt::format("bias {} must hold {} contiguous values", b.shape().str(), cout));
}

Shape out_shape(const Shape& x, int cout, const Conv2dParams& p) {
  return {x.n, cout, p.out_size(x.h), p.out_size(x.w)};
}

uint32_t n_chunks(const Shape& y) {
  return uint32_t((uint64_t(y.n) * y.hw() + kChunkPx - 1) / kChunkPx);
}

}  // namespace

void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p) {
  const char* op = "conv2d_forward";
  check_params(op, p);
  const int cout = w.n();
  check_weights(op, w, b, x.c(), cout, p);
  require(b.defined(), op, "bias required");
  Shape ys = out_shape(x.shape(), cout, p);
  require(y.shape() == ys, op,
          fmt::format("output {} != expected {} for input {}", y.shape().str(), ys.str(),
                      x.shape().str()));
  Context& ctx = rec.context();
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
  const Kernel& k = ctx.kernels().get("conv2d_naive_forward", 4);
  rec.dispatch(k, {in(x), in(w), in(b), out(y)}, pc, groups(uint64_t(ys.numel()), 64));
}

void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, bool accumulate) {
  const char* op = "conv2d_grad_input";
  check_params(op, p);
  const int cout = w.n();
  check_weights(op, w, Tensor{}, dx.c(), cout, p);
  Shape ys = out_shape(dx.shape(), cout, p);
  require(dy.shape() == ys, op,
          fmt::format("output gradient {} != expected {} for input {}", dy.shape().str(), ys.str(),
                      dx.shape().str()));
  require(!p.lrelu || y.shape() == ys, op, "forward output y required for the fused LReLU");
  const Tensor& yy = p.lrelu ? y : dy;
  Context& ctx = rec.context();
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
  const Kernel& k = ctx.kernels().get("conv2d_naive_grad_input", 4);
  rec.dispatch(k, {in(dy), in(yy), in(w), out(dx)}, pc, groups(uint64_t(dx.numel()), 64));
}

size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p) {
  Shape ys = out_shape(x_shape, cout, p);
  size_t entries = size_t(cout) * x_shape.c * p.k * p.k + cout;
  return entries * n_chunks(ys);
}

void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                        const Tensor& scratch) {
  const char* op = "conv2d_grad_weight";
  check_params(op, p);
  const int cout = dw.n();
  check_weights(op, dw, db, x.c(), cout, p);
  require(db.defined(), op, "bias gradient required");
  Shape ys = out_shape(x.shape(), cout, p);
  require(dy.shape() == ys, op,
          fmt::format("output gradient {} != expected {} for input {}", dy.shape().str(), ys.str(),
                      x.shape().str()));
  require(!p.lrelu || y.shape() == ys, op, "forward output y required for the fused LReLU");
  size_t need = conv2d_grad_weight_scratch_floats(x.shape(), cout, p);
  require(scratch.defined() && size_t(scratch.numel()) >= need && scratch.contiguous(), op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  const Tensor& yy = p.lrelu ? y : dy;
  Context& ctx = rec.context();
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
  const Kernel& k1 = ctx.kernels().get("conv2d_naive_grad_weight", 4);
  rec.dispatch(k1, {in(dy), in(yy), in(x), out(part)}, pc, groups(ne, 64), nc);
  struct {
    uint32_t p_off, dw_off, db_off, n_w, n_entries, n_chunks, accumulate;
  } pc2{bind_offset(ctx, part), bind_offset(ctx, dw), bind_offset(ctx, db), nw, ne, nc,
        accumulate ? 1u : 0u};
  const Kernel& k2 = ctx.kernels().get("conv2d_reduce_partials", 3);
  rec.dispatch(k2, {in(part), out(dw), out(db)}, pc2, groups(ne, 64));
}

}  // namespace occ::ops

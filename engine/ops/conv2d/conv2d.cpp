// conv2d's API (engine/ops/conv2d.h): the variant choice (packed or plain kernels, a
// mirror or not) and the forward and grad-input passes. Grad-weight and the fused backward
// are in grad_weight.cpp.
#include <fmt/format.h>

#include <algorithm>

#include "engine/ops/conv2d/internal.h"
#include "engine/ops/op_util.h"

namespace occ::ops {

using namespace conv2d_detail;

std::optional<Shape> conv2d_mirror_shape(Context& ctx, Shape x, const Conv2dParams& p,
                                         const Conv2dTuning& t) {
  check_params("conv2d_mirror_shape", p);
  // Mirrors off (t.mirrors): each conv packs its input, and no memory is held from the
  // forward to the weight gradient.
  if (!t.packed || !t.mirrors || reduces_to_1x1(x, p)) return std::nullopt;
  const Packed g = mirror_plan(x, 8, p, t);
  if (uint64_t(g.hp) * g.wp >= (1u << 24)) return std::nullopt;  // the packing's row division
  const Shape s{x.n, int(g.ncb), int(g.hp), int(g.wp) * 8};
  if (uint64_t(s.numel()) / 4 > ctx.limits().maxTexelBufferElements) return std::nullopt;
  return s;
}

void conv2d_pack_mirror(Recorder& rec, const Tensor& x, int c0, int c1, const Tensor& mirror,
                        const Conv2dParams& p, const Conv2dTuning& t) {
  const char* op = "conv2d_pack_mirror";
  check_params(op, p);
  require(0 <= c0 && c0 < c1 && c1 <= x.c(), op,
          fmt::format("channels [{}, {}) of {}", c0, c1, x.shape().str()));
  Packed g = mirror_plan(x.shape(), 8, p, t);
  check_mirror(op, mirror, g);
  Context& ctx = rec.context();
  const int b0 = c0 / 8, nb = (c1 + 7) / 8 - b0;
  const Tensor dst = mirror.channels(b0, nb);
  // Each dispatch's destination must bind within maxStorageBufferRange: blocks in chunks
  // when one sample's pass it, samples in slices.
  const int bfit = std::min(nb, channels_fitting(ctx, dst.batch(0, 1)));
  for (int cb = 0; cb < nb; cb += bfit) {
    const int bn = std::min(bfit, nb - cb), ch0 = 8 * (b0 + cb), chn = std::min(8 * bn, c1 - ch0);
    const Tensor d = dst.channels(cb, bn);
    over_batch_slices(ctx, {d}, x.n(), [&](int n0, int cnt) {
      pack_input(rec, x.batch(n0, cnt).channels(ch0, chn), Tensor{}, d.batch(n0, cnt), cnt, chn,
                 x.h(), x.w(), uint32_t(bn), g.hp, g.wp, g.pad, 1, t, sample_blocks(mirror));
    });
  }
}

size_t conv2d_forward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                     const Conv2dTuning& t, bool mirror) {
  if (mirror) return mirror_plan(x_shape, cout, p, t).weight_floats() + kSlack + 16;
  return forward_plan(x_shape, cout, p, t).floats() + kSlack + 16;
}

void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p, const Conv2dTuning& t,
                    const Tensor& scratch, const Tensor& mirror) {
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
  rec.add_flops(pass_flops(x.shape(), cout, p));
  if (mirror.defined()) {
    require(conv2d_mirror_shape(ctx, x.shape(), p, t).has_value(), op,
            "this conv cannot read a mirror (see conv2d_mirror_shape)");
    const Packed g = mirror_plan(x.shape(), cout, p, t);
    check_mirror(op, mirror, g);
    run_packed(rec, op, g, x, Tensor{}, w, false, b, y, p.lrelu, false, scratch, t, mirror);
    return;
  }
  if (t.packed) {
    run_packed(rec, op, forward_plan(x.shape(), cout, p, t), x, Tensor{}, w, false, b, y, p.lrelu,
               false, scratch, t);
    return;
  }
  naive_forward(rec, x, w, b, y, p);
}

size_t conv2d_grad_input_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                        const Conv2dTuning& t) {
  return grad_input_plan(x_shape, cout, p, t).floats() + kSlack + 16;
}

namespace conv2d_detail {

void check_grad_input(const char* op, const Tensor& dy, const Tensor& y, const Tensor& w,
                      const Tensor& dx, const Conv2dParams& p) {
  check_params(op, p);
  const int cout = w.n();
  check_weights(op, w, Tensor{}, dx.c(), cout, p);
  Shape ys = out_shape(dx.shape(), cout, p);
  require(dy.shape() == ys, op,
          fmt::format("output gradient {} != expected {} for input {}", dy.shape().str(), ys.str(),
                      dx.shape().str()));
  require(!p.lrelu || y.shape() == ys, op, "forward output y required for the fused LReLU");
}

}  // namespace conv2d_detail

void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, const Conv2dTuning& t,
                       bool accumulate, const Tensor& scratch) {
  const char* op = "conv2d_grad_input";
  check_grad_input(op, dy, y, w, dx, p);
  const int cout = w.n();
  rec.add_flops(pass_flops(dx.shape(), cout, p));
  if (t.packed) {
    run_packed(rec, op, grad_input_plan(dx.shape(), cout, p, t), dy, p.lrelu ? y : Tensor{}, w,
               true, Tensor{}, dx, false, accumulate, scratch, t);
    return;
  }
  naive_grad_input(rec, dy, y, w, dx, p, accumulate);
}

}  // namespace occ::ops

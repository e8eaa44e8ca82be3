#include "engine/ops/correlation.h"

#include <fmt/format.h>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

// Pixels of a row an invocation takes, forward and backward (see the shaders): 8 where a
// row has 8 or more (wider tiles share more gathers; docs/BENCH.md), else 4 (an 8-pixel
// tile would compute 4-6 columns past a 2- or 4-pixel row).
int tile_px(int w) {
  return w >= 8 ? 8 : 4;
}
// Channels an invocation of the backward takes.
constexpr int kCb = 16;

struct ForwardPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns, y_off, y_cs, y_ns;
  uint32_t c, h, w, lrelu, tiles_x;
};

struct BackwardPC {
  uint32_t g_off, g_cs, g_ns, y_off, y_cs, y_ns;
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t da_off, da_cs, da_ns, db_off, db_cs, db_ns;
  uint32_t c, h, w, lrelu, tiles_x, accumulate, cblocks, n;
};

void check_features(const char* op, const Tensor& fa, const Tensor& fb, int radius) {
  require(radius >= 0 && radius <= 16, op, fmt::format("radius {} outside 0..16", radius));
  require(fa.defined() && fb.defined(), op, "feature maps must be defined");
  require(fa.shape() == fb.shape(), op,
          fmt::format("feature maps differ: {} vs {}", fa.shape().str(), fb.shape().str()));
}

Shape volume_shape(const Tensor& fa, int radius) {
  const int d = 2 * radius + 1;
  return {fa.n(), d * d, fa.h(), fa.w()};
}

// Multiply-adds of one volume (each of its entries a C-long dot product), 2 flops each; the
// backward's each target takes as many.
double volume_flops(const Tensor& fa, int radius) {
  return 2.0 * double(volume_shape(fa, radius).numel()) * fa.c();
}

}  // namespace

void correlation_forward(Recorder& rec, const Tensor& fa, const Tensor& fb, const Tensor& y,
                         int radius, bool lrelu) {
  const char* op = "correlation_forward";
  check_features(op, fa, fb, radius);
  const Shape vs = volume_shape(fa, radius);
  require(y.shape() == vs, op, fmt::format("output {} != expected {}", y.shape().str(), vs.str()));
  Context& ctx = rec.context();
  rec.add_flops(volume_flops(fa, radius));
  auto a = view_pc(ctx, fa), b = view_pc(ctx, fb), o = view_pc(ctx, y);
  const int px = tile_px(fa.w());
  const uint32_t tiles_x = uint32_t((fa.w() + px - 1) / px);
  ForwardPC pc{a.off,
               a.cs,
               a.ns,
               b.off,
               b.cs,
               b.ns,
               o.off,
               o.cs,
               o.ns,
               uint32_t(fa.c()),
               uint32_t(fa.h()),
               uint32_t(fa.w()),
               lrelu ? 1u : 0u,
               tiles_x};
  const Kernel& k =
      ctx.kernels().get(engine_shaders()["correlation_forward"], 3, {radius, px}, 0b011);
  rec.dispatch(k, {in_texels(fa), in_texels(fb), out(y)}, pc,
               groups(uint64_t(fa.h()) * tiles_x, 64), uint32_t(2 * radius + 1), uint32_t(fa.n()));
}

void correlation_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& fa,
                          const Tensor& fb, const Tensor& dfa, const Tensor& dfb, int radius,
                          bool lrelu, bool accumulate) {
  const char* op = "correlation_backward";
  check_features(op, fa, fb, radius);
  const Shape vs = volume_shape(fa, radius);
  require(dy.shape() == vs, op,
          fmt::format("gradient {} != expected {}", dy.shape().str(), vs.str()));
  require(!lrelu || y.shape() == vs, op,
          fmt::format("lrelu needs the forward output {}", vs.str()));
  require(!dfa.defined() || dfa.shape() == fa.shape(), op,
          fmt::format("dfa {} != fa {}", dfa.shape().str(), fa.shape().str()));
  require(!dfb.defined() || dfb.shape() == fb.shape(), op,
          fmt::format("dfb {} != fb {}", dfb.shape().str(), fb.shape().str()));
  if (!dfa.defined() && !dfb.defined()) return;
  Context& ctx = rec.context();
  const Tensor& ty = lrelu ? y : dy;
  const Tensor& ta = dfa.defined() ? dfa : dfb;
  const Tensor& tb = dfb.defined() ? dfb : dfa;
  auto g = view_pc(ctx, dy), vy = view_pc(ctx, ty), a = view_pc(ctx, fa), b = view_pc(ctx, fb);
  auto da = view_pc(ctx, ta), db = view_pc(ctx, tb);
  const int px = tile_px(fa.w());
  const uint32_t tiles_x = uint32_t((fa.w() + px - 1) / px);
  BackwardPC pc{g.off,
                g.cs,
                g.ns,
                vy.off,
                vy.cs,
                vy.ns,
                a.off,
                a.cs,
                a.ns,
                b.off,
                b.cs,
                b.ns,
                da.off,
                da.cs,
                da.ns,
                db.off,
                db.cs,
                db.ns,
                uint32_t(fa.c()),
                uint32_t(fa.h()),
                uint32_t(fa.w()),
                lrelu ? 1u : 0u,
                tiles_x,
                accumulate ? 1u : 0u,
                uint32_t((fa.c() + kCb - 1) / kCb),
                uint32_t(fa.n())};
  // One flat range of (sample, channel block, tile) invocations, folded into x and z.
  const FoldedGroups fg = folded_groups(uint64_t(fa.n()) * fa.h() * tiles_x * pc.cblocks, 64);
  for (int target = 0; target < 2; ++target) {
    if (!(target == 0 ? dfa : dfb).defined()) continue;
    rec.add_flops(volume_flops(fa, radius));
    const Kernel& k = ctx.kernels().get(engine_shaders()["correlation_backward"], 6,
                                        {radius, px, kCb, target}, 0b001111);
    rec.dispatch(k,
                 {in_texels(dy), in_texels(ty), in_texels(fa), in_texels(fb),
                  Access{ta, target == 0}, Access{tb, target == 1}},
                 pc, fg.x, 1, fg.z);
  }
}

}  // namespace occ::ops

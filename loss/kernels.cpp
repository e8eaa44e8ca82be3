#include "loss/kernels.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::loss::kernels {
using namespace occ::ops;  // the engine's op helpers (require, view_pc, groups, ...)
namespace {

constexpr uint32_t kLocal = 64;        // LOSS_LOCAL in shaders/loss/loss_common.glsl
constexpr uint32_t kPsiPerInv = 4;     // pixels per invocation, loss_psi_forward
constexpr uint32_t kCensusPerInv = 2;  // pixels per invocation, loss_census_forward
constexpr uint32_t kSmoothPerInv = 8;  // elements per invocation, loss_smooth_forward
constexpr uint32_t kHasA = 1, kHasB = 2, kComplementA = 4;

uint32_t groups_per_dir(uint64_t items, uint32_t per_inv) {
  return std::max<uint32_t>(1, groups(items, kLocal * per_inv));
}

void check_halves(const char* op, const Tensor& t, int half_batch) {
  require(half_batch > 0 && t.n() == 2 * half_batch, op,
          fmt::format("batch {} is not 2 x half batch {}", t.n(), half_batch));
}

void check_scalar(const char* op, const Tensor& t, int64_t count, const char* what) {
  require(t.defined() && t.numel() == count && t.contiguous(), op,
          fmt::format("{} must be a contiguous tensor of {} element(s), got {}", what, count,
                      t.defined() ? t.shape().str() : "none"));
}

void check_mask(const char* op, const Tensor& m, const Shape& s, const char* what) {
  if (!m.defined()) return;
  require(m.n() == s.n && m.c() == 1 && m.h() == s.h && m.w() == s.w, op,
          fmt::format("{} {} must be {}x1x{}x{}", what, m.shape().str(), s.n, s.h, s.w));
}

void check_same(const char* op, const Tensor& t, const Shape& s, const char* what) {
  if (!t.defined()) return;
  require(t.shape() == s, op, fmt::format("{} {} != {}", what, t.shape().str(), s.str()));
}

uint32_t weight_flags(const LossWeights& w) {
  return (w.a.defined() ? kHasA : 0) | (w.b.defined() ? kHasB : 0) |
         (w.a.defined() && w.complement_a ? kComplementA : 0);
}

struct FinalizePC {
  uint32_t p_off, l_off, norm_off, groups, mode;
  float inv0, inv1;
};

void finalize(Recorder& rec, const Tensor& partials, uint32_t g, uint32_t mode, float inv0,
              float inv1, const Tensor& loss, const Tensor& norm) {
  Context& ctx = rec.context();
  FinalizePC pc{bind_offset(ctx, partials),
                bind_offset(ctx, loss),
                bind_offset(ctx, norm),
                g,
                mode,
                inv0,
                inv1};
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_finalize"], 3),
               {in(partials), out(loss), out(norm)}, pc, 1);
}

void check_partials(const char* op, const Tensor& p, const Shape& want) {
  require(p.defined() && p.contiguous() && p.numel() >= want.numel(), op,
          fmt::format("partials must be a contiguous tensor of >= {} elements, got {}",
                      want.numel(), p.defined() ? p.shape().str() : "none"));
}

}  // namespace

// ---------------------------------------------------------------- masked psi
Shape psi_loss_partials(Shape image) {
  uint64_t per_dir = uint64_t(image.n / 2) * image.hw();
  return Shape{1, 1, 1, int(4 * groups_per_dir(per_dir, kPsiPerInv))};
}

struct PsiForwardPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t wa_off, wa_ns, wb_off, wb_ns, p_off;
  uint32_t half_n, c, hw, groups, per_inv, flags;
};

void psi_loss_forward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                      int half_batch, const Tensor& partials, const Tensor& loss,
                      const Tensor& norm) {
  const char* op = "psi_loss_forward";
  const Shape& s = a.shape();
  check_halves(op, a, half_batch);
  check_same(op, b, s, "second input");
  check_mask(op, w.a, s, "weight a");
  check_mask(op, w.b, s, "weight b");
  check_scalar(op, loss, 1, "loss");
  check_scalar(op, norm, kNormFloats, "norm");
  check_partials(op, partials, psi_loss_partials(s));
  Context& ctx = rec.context();
  uint32_t g = groups_per_dir(uint64_t(half_batch) * s.hw(), kPsiPerInv);
  const Tensor& wa = w.a.defined() ? w.a : a;
  const Tensor& wb = w.b.defined() ? w.b : a;
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b), vwa = view_pc(ctx, wa), vwb = view_pc(ctx, wb);
  PsiForwardPC pc{va.off,
                  va.cs,
                  va.ns,
                  vb.off,
                  vb.cs,
                  vb.ns,
                  vwa.off,
                  vwa.ns,
                  vwb.off,
                  vwb.ns,
                  bind_offset(ctx, partials),
                  uint32_t(half_batch),
                  uint32_t(s.c),
                  uint32_t(s.hw()),
                  g,
                  kPsiPerInv,
                  weight_flags(w)};
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_psi_forward"], 5, {}, 0b01111),
               {in_texels(a), in_texels(b), in_texels(wa), in_texels(wb), out(partials)}, pc, g, 2);
  finalize(rec, partials, g, 0, 0, 0, loss, norm);
}

struct PsiBackwardPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t wa_off, wa_ns, wb_off, wb_ns;
  uint32_t norm_off, gloss_off;
  uint32_t ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint32_t half_n, c, hw, flags;
};

void psi_loss_backward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                       int half_batch, const Tensor& norm, const Tensor& grad_loss,
                       const Tensor& grad_a, bool accumulate_a, const Tensor& grad_b,
                       bool accumulate_b) {
  const char* op = "psi_loss_backward";
  const Shape& s = a.shape();
  check_halves(op, a, half_batch);
  check_same(op, b, s, "second input");
  check_same(op, grad_a, s, "grad_a");
  check_same(op, grad_b, s, "grad_b");
  check_mask(op, w.a, s, "weight a");
  check_mask(op, w.b, s, "weight b");
  check_scalar(op, norm, kNormFloats, "norm");
  check_scalar(op, grad_loss, 1, "grad_loss");
  if (!grad_a.defined() && !grad_b.defined()) return;
  Context& ctx = rec.context();
  const Tensor& wa = w.a.defined() ? w.a : a;
  const Tensor& wb = w.b.defined() ? w.b : a;
  const Tensor& ga = grad_a.defined() ? grad_a : grad_b;
  const Tensor& gb = grad_b.defined() ? grad_b : grad_a;
  uint32_t flags = (grad_a.defined() ? 1u : 0u) | (grad_b.defined() ? 2u : 0u) |
                   (accumulate_a ? 4u : 0u) | (accumulate_b ? 8u : 0u) | (weight_flags(w) << 4);
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b), vwa = view_pc(ctx, wa), vwb = view_pc(ctx, wb);
  auto vga = view_pc(ctx, ga), vgb = view_pc(ctx, gb);
  PsiBackwardPC pc{va.off,
                   va.cs,
                   va.ns,
                   vb.off,
                   vb.cs,
                   vb.ns,
                   vwa.off,
                   vwa.ns,
                   vwb.off,
                   vwb.ns,
                   bind_offset(ctx, norm),
                   bind_offset(ctx, grad_loss),
                   vga.off,
                   vga.cs,
                   vga.ns,
                   vgb.off,
                   vgb.cs,
                   vgb.ns,
                   uint32_t(half_batch),
                   uint32_t(s.c),
                   uint32_t(s.hw()),
                   flags};
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_psi_backward"], 8, {}, 0b00111111),
               {in_texels(a), in_texels(b), in_texels(wa), in_texels(wb), in_texels(norm),
                in_texels(grad_loss), out(ga), out(gb)},
               pc, groups(uint64_t(s.numel()), 256));
}

// ---------------------------------------------------------------- census
Shape census_partials(Shape image) {
  uint64_t per_dir = uint64_t(image.n / 2) * image.hw();
  return Shape{1, 1, 1, int(4 * groups_per_dir(per_dir, kCensusPerInv))};
}
Shape census_saved_shape(Shape image) {
  return Shape{image.n, 1, image.h, image.w};
}

struct CensusForwardPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t wa_off, wa_ns, wb_off, wb_ns, p_off;
  uint32_t s_off, s_ns;
  uint32_t half_n, h, w, groups, per_inv, flags;
};

void census_forward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                    int half_batch, const Tensor& partials, const Tensor& saved, const Tensor& loss,
                    const Tensor& norm) {
  const char* op = "census_forward";
  const Shape& s = a.shape();
  check_halves(op, a, half_batch);
  require(s.c == 3, op, fmt::format("images {} must have 3 channels (RGB)", s.str()));
  check_same(op, b, s, "second image");
  check_mask(op, w.a, s, "weight a");
  check_mask(op, w.b, s, "weight b");
  require(saved.defined(), op, "saved must be given");
  check_same(op, saved, census_saved_shape(s), "saved");
  check_scalar(op, loss, 1, "loss");
  check_scalar(op, norm, kNormFloats, "norm");
  check_partials(op, partials, census_partials(s));
  Context& ctx = rec.context();
  uint32_t g = groups_per_dir(uint64_t(half_batch) * s.hw(), kCensusPerInv);
  const Tensor& wa = w.a.defined() ? w.a : a;
  const Tensor& wb = w.b.defined() ? w.b : a;
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b), vwa = view_pc(ctx, wa), vwb = view_pc(ctx, wb);
  auto vs = view_pc(ctx, saved);
  CensusForwardPC pc{va.off,
                     va.cs,
                     va.ns,
                     vb.off,
                     vb.cs,
                     vb.ns,
                     vwa.off,
                     vwa.ns,
                     vwb.off,
                     vwb.ns,
                     bind_offset(ctx, partials),
                     vs.off,
                     vs.ns,
                     uint32_t(half_batch),
                     uint32_t(s.h),
                     uint32_t(s.w),
                     g,
                     kCensusPerInv,
                     weight_flags(w)};
  rec.dispatch(
      ctx.kernels().get(loss_shaders()["loss_census_forward"], 6, {}, 0b001111),
      {in_texels(a), in_texels(b), in_texels(wa), in_texels(wb), out(partials), out(saved)}, pc, g,
      2);
  finalize(rec, partials, g, 0, 0, 0, loss, norm);
}

struct CensusBackwardPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t s_off, s_ns, norm_off, gloss_off;
  uint32_t ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint32_t half_n, h, w, flags, tiles_x;
};
constexpr int kCensusBackwardPx = 4;  // pixels a row an invocation (the shader's PX)

void census_backward(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& saved,
                     int half_batch, const Tensor& norm, const Tensor& grad_loss,
                     const Tensor& grad_a, bool accumulate_a, const Tensor& grad_b,
                     bool accumulate_b) {
  const char* op = "census_backward";
  const Shape& s = a.shape();
  check_halves(op, a, half_batch);
  require(s.c == 3, op, fmt::format("images {} must have 3 channels (RGB)", s.str()));
  check_same(op, b, s, "second image");
  require(saved.defined(), op, "saved must be given");
  check_same(op, saved, census_saved_shape(s), "saved");
  check_same(op, grad_a, s, "grad_a");
  check_same(op, grad_b, s, "grad_b");
  check_scalar(op, norm, kNormFloats, "norm");
  check_scalar(op, grad_loss, 1, "grad_loss");
  if (!grad_a.defined() && !grad_b.defined()) return;
  Context& ctx = rec.context();
  const Tensor& ga = grad_a.defined() ? grad_a : grad_b;
  const Tensor& gb = grad_b.defined() ? grad_b : grad_a;
  uint32_t flags = (grad_a.defined() ? 1u : 0u) | (grad_b.defined() ? 2u : 0u) |
                   (accumulate_a ? 4u : 0u) | (accumulate_b ? 8u : 0u);
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b), vs = view_pc(ctx, saved);
  auto vga = view_pc(ctx, ga), vgb = view_pc(ctx, gb);
  CensusBackwardPC pc{va.off,
                      va.cs,
                      va.ns,
                      vb.off,
                      vb.cs,
                      vb.ns,
                      vs.off,
                      vs.ns,
                      bind_offset(ctx, norm),
                      bind_offset(ctx, grad_loss),
                      vga.off,
                      vga.cs,
                      vga.ns,
                      vgb.off,
                      vgb.cs,
                      vgb.ns,
                      uint32_t(half_batch),
                      uint32_t(s.h),
                      uint32_t(s.w),
                      flags,
                      uint32_t((s.w + kCensusBackwardPx - 1) / kCensusBackwardPx)};
  rec.dispatch(
      ctx.kernels().get(loss_shaders()["loss_census_backward"], 7, {}, 0b0000111),
      {in_texels(a), in_texels(b), in_texels(saved), in(norm), in(grad_loss), out(ga), out(gb)}, pc,
      groups(uint64_t(s.n) * s.h * pc.tiles_x, kLocal));
}

// ---------------------------------------------------------------- smoothness
namespace {
uint32_t smooth_groups(const Shape& flow) {
  return groups_per_dir(uint64_t(flow.n / 2) * flow.c * flow.hw(), kSmoothPerInv);
}
// 1 / (number of difference elements of one direction); 0 when there is none.
void smooth_inv(const Shape& s, float* inv_x, float* inv_y) {
  double nx = double(s.n / 2) * s.c * s.h * (s.w - 1), ny = double(s.n / 2) * s.c * (s.h - 1) * s.w;
  *inv_x = nx > 0 ? float(1.0 / nx) : 0.0f;
  *inv_y = ny > 0 ? float(1.0 / ny) : 0.0f;
}
// The image binding and its view: the flow itself stands in when there is no weighting
// (the shaders do not read it then).
struct EdgeBinding {
  Tensor image;
  ViewPC view;
  float edge;
};
EdgeBinding edge_binding(const char* op, Context& ctx, const Tensor& flow, const SmoothEdge& w) {
  require(std::isfinite(w.edge) && w.edge >= 0, op, "edge weighting must be finite and >= 0");
  if (w.edge == 0) return {flow, view_pc(ctx, flow), 0.0f};
  require(w.image.defined(), op, "edge weighting needs the image");
  const Shape& s = flow.shape();
  check_same(op, w.image, Shape{s.n, 3, s.h, s.w}, "image");
  return {w.image, view_pc(ctx, w.image), w.edge};
}
}  // namespace

// 2 partials per workgroup and direction, plus 2 floats where loss_finalize writes the
// inverse counts (its `norm` output, unused by the backward).
Shape smoothness_partials(Shape flow) {
  return Shape{1, 1, 1, int(4 * smooth_groups(flow) + 2)};
}

struct SmoothForwardPC {
  uint32_t f_off, f_cs, f_ns, p_off;
  uint32_t half_n, c, h, w, groups, per_inv;
  uint32_t i_off, i_cs, i_ns;
  float edge;
};

void smoothness_forward(Recorder& rec, const Tensor& flow, int half_batch, const Tensor& partials,
                        const Tensor& loss, const SmoothEdge& weights) {
  const char* op = "smoothness_forward";
  const Shape& s = flow.shape();
  check_halves(op, flow, half_batch);
  check_scalar(op, loss, 1, "loss");
  Shape ps = smoothness_partials(s);
  check_partials(op, partials, ps);
  Context& ctx = rec.context();
  uint32_t g = smooth_groups(s);
  auto vf = view_pc(ctx, flow);
  EdgeBinding eb = edge_binding(op, ctx, flow, weights);
  SmoothForwardPC pc{vf.off,
                     vf.cs,
                     vf.ns,
                     bind_offset(ctx, partials),
                     uint32_t(half_batch),
                     uint32_t(s.c),
                     uint32_t(s.h),
                     uint32_t(s.w),
                     g,
                     kSmoothPerInv,
                     eb.view.off,
                     eb.view.cs,
                     eb.view.ns,
                     eb.edge};
  Tensor sums(partials.buffer(), partials.offset(), Shape{1, 1, 1, int(4 * g)});
  Tensor tail(partials.buffer(), partials.offset() + 4ull * 4 * g, Shape{1, 1, 1, 2});
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_smooth_forward"], 3, {}, 0b101),
               {in_texels(flow), out(sums), in_texels(eb.image)}, pc, g, 2);
  float ix, iy;
  smooth_inv(s, &ix, &iy);
  finalize(rec, sums, g, 1, ix, iy, loss, tail);
}

struct SmoothBackwardPC {
  uint32_t f_off, f_cs, f_ns, gloss_off, g_off, g_cs, g_ns;
  uint32_t n, c, h, w, accumulate;
  float inv_x, inv_y;
  uint32_t i_off, i_cs, i_ns;
  float edge;
};

void smoothness_backward(Recorder& rec, const Tensor& flow, int half_batch, const Tensor& grad_loss,
                         const Tensor& grad_flow, bool accumulate, const SmoothEdge& weights) {
  const char* op = "smoothness_backward";
  const Shape& s = flow.shape();
  check_halves(op, flow, half_batch);
  check_scalar(op, grad_loss, 1, "grad_loss");
  require(grad_flow.defined(), op, "grad_flow must be given");
  check_same(op, grad_flow, s, "grad_flow");
  Context& ctx = rec.context();
  float ix, iy;
  smooth_inv(s, &ix, &iy);
  auto vf = view_pc(ctx, flow), vg = view_pc(ctx, grad_flow);
  EdgeBinding eb = edge_binding(op, ctx, flow, weights);
  SmoothBackwardPC pc{vf.off,
                      vf.cs,
                      vf.ns,
                      bind_offset(ctx, grad_loss),
                      vg.off,
                      vg.cs,
                      vg.ns,
                      uint32_t(s.n),
                      uint32_t(s.c),
                      uint32_t(s.h),
                      uint32_t(s.w),
                      accumulate ? 1u : 0u,
                      ix,
                      iy,
                      eb.view.off,
                      eb.view.cs,
                      eb.view.ns,
                      eb.edge};
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_smooth_backward"], 4, {}, 0b1011),
               {in_texels(flow), in_texels(grad_loss), out(grad_flow), in_texels(eb.image)}, pc,
               groups(uint64_t(s.numel()), 256));
}

// ---------------------------------------------------------------- mask_out
struct MaskOutPC {
  uint32_t x_off, x_cs, x_ns, m_off, m_ns, y_off, y_cs, y_ns;
  uint32_t n, c, hw, accumulate;
};

void mask_out(Recorder& rec, const Tensor& x, const Tensor& mask, const Tensor& y,
              bool accumulate) {
  const char* op = "mask_out";
  const Shape& s = x.shape();
  check_mask(op, mask, s, "mask");
  require(mask.defined(), op, "mask must be given");
  check_same(op, y, s, "output");
  Context& ctx = rec.context();
  auto vx = view_pc(ctx, x), vm = view_pc(ctx, mask), vy = view_pc(ctx, y);
  MaskOutPC pc{vx.off,
               vx.cs,
               vx.ns,
               vm.off,
               vm.ns,
               vy.off,
               vy.cs,
               vy.ns,
               uint32_t(s.n),
               uint32_t(s.c),
               uint32_t(s.hw()),
               accumulate ? 1u : 0u};
  rec.dispatch(ctx.kernels().get(loss_shaders()["loss_mask_out"], 3), {in(x), in(mask), out(y)}, pc,
               groups(uint64_t(s.numel()), 256));
}

}  // namespace occ::loss::kernels

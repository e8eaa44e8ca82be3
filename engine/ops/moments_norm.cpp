#include "engine/ops/moments_norm.h"

#include <fmt/format.h>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

constexpr int64_t kK = 16;  // REDUCE_K in shaders/engine/reduce_common.glsl

struct PartialPC {
  ViewPC x0, x1, y0, y1;
  uint32_t c, hw, stride, p_off;
  float inv_hw;
};
struct MergePC {
  uint32_t p_off, sample_stride, m, stride, s_off;
  float eps;
};
struct ForwardPC {
  ViewPC x0, x1, y0, y1;
  uint32_t c, hw, s_off, total;
  float inv_hw, inv_c;
};
struct BackwardPC {
  ViewPC g0, g1, y0, y1, d0, d1;
  uint32_t c, hw, s_off, d_off, want0, want1, total;
  float inv_hw, inv_c;
};

// Planes smaller than a workgroup are taken in one flat range (moments_norm_index.glsl).
constexpr int64_t kFlatBelow = 256;

// The elementwise passes' grid (an invocation takes an element of both maps): FLAT (x
// folded with z: the element) or 2-D (x: the pixel, y: the plane).
struct ApplyGrid {
  bool flat;
  uint32_t x, y, z;
};
ApplyGrid apply_grid(const Tensor& a) {
  const int64_t hw = a.shape().hw(), total = a.numel();
  if (hw < kFlatBelow) {
    FoldedGroups fg = folded_groups(uint64_t(total), 256);
    return {true, fg.x, 1, fg.z};
  }
  return {false, groups(uint64_t(hw), 256), uint32_t(a.n() * a.c()), 1};
}

// Partial triples of one sample: 16 of its 2 * C * H * W values each.
int64_t partials_per_sample(const Tensor& a) {
  return ceil_div(2 * int64_t(a.c()) * a.shape().hw(), kK);
}

void check_pair(const char* op, const Tensor& a, const Tensor& b, const Tensor& ya,
                const Tensor& yb, const Tensor& stats) {
  require(a.defined() && b.defined() && ya.defined() && yb.defined(), op,
          "maps and outputs must be defined");
  require(a.shape() == b.shape(), op,
          fmt::format("maps differ: {} vs {}", a.shape().str(), b.shape().str()));
  require(ya.shape() == a.shape() && yb.shape() == a.shape(), op,
          fmt::format("normalised maps {} / {} != {}", ya.shape().str(), yb.shape().str(),
                      a.shape().str()));
  require(a.numel() > 0, op, "empty maps");
  require(stats.defined() && stats.contiguous() && stats.numel() == 2 * int64_t(a.n()), op,
          fmt::format("stats must be a contiguous {} x 2 x 1 x 1 tensor, got {}", a.n(),
                      stats.shape().str()));
  require(int64_t(a.n()) * 2 * a.c() <= 65535, op,
          fmt::format("{}: more than 65,535 planes", a.shape().str()));
  require(int64_t(a.n()) * partials_per_sample(a) * 3 < (int64_t(1) << 31), op,
          "more than 2^31 partials");
  require(a.shape().hw() * 2 * a.c() < (int64_t(1) << 24), op,
          fmt::format("{}: a sample of 2^24 values or more (float counts and the shaders' "
                      "float-division indexing would round)",
                      a.shape().str()));
  require(a.shape().hw() >= kFlatBelow || a.numel() < (int64_t(1) << 24), op,
          fmt::format("{}: small planes of 2^24 values or more", a.shape().str()));
}

void check_scratch(const char* op, const Tensor& a, const Tensor& scratch) {
  require(scratch.contiguous(), op, "scratch must be contiguous");
  require(scratch.numel() >= moments_norm_scratch_size(a), op,
          fmt::format("scratch of {} floats, needs {} (moments_norm_scratch_size)", scratch.numel(),
                      moments_norm_scratch_size(a)));
}

// The partial pass over (x0, x1) [and (y0, y1) in mode 1] into p, then merges until one
// result a sample lands in `result` (N x 2 floats).
void reduce_pairs(Recorder& rec, uint32_t mode, const Tensor& x0, const Tensor& x1,
                  const Tensor& y0, const Tensor& y1, const Tensor& p, const Tensor& result,
                  float eps) {
  Context& ctx = rec.context();
  const int n = x0.n();
  const int64_t per = partials_per_sample(x0);
  PartialPC pc{view_pc(ctx, x0), view_pc(ctx, x1),    view_pc(ctx, y0),
               view_pc(ctx, y1), uint32_t(x0.c()),    uint32_t(x0.shape().hw()),
               uint32_t(per),    bind_offset(ctx, p), 1.0f / float(x0.shape().hw())};
  const Kernel& partial =
      ctx.kernels().get(engine_shaders()["moments_norm_partial"], 5, {int32_t(mode)}, 0b01111);
  FoldedGroups fg = folded_groups(uint64_t(per), 256);
  rec.dispatch(partial, {in_texels(x0), in_texels(x1), in_texels(y0), in_texels(y1), out(p)}, pc,
               fg.x, uint32_t(n), fg.z);
  const Kernel& merge =
      ctx.kernels().get(engine_shaders()["moments_norm_merge"], 2, {int32_t(mode), 0});
  int64_t m = per;
  while (m > kK) {
    const int64_t stride = ceil_div(m, kK);
    MergePC mp{bind_offset(ctx, p), uint32_t(3 * per), uint32_t(m), uint32_t(stride), 0u, eps};
    FoldedGroups g = folded_groups(uint64_t(stride), 256);
    rec.dispatch(merge, {out(p), out(result)}, mp, g.x, uint32_t(n), g.z);
    m = stride;
  }
  const Kernel& last =
      ctx.kernels().get(engine_shaders()["moments_norm_merge"], 2, {int32_t(mode), 1});
  MergePC mp{
      bind_offset(ctx, p), uint32_t(3 * per), uint32_t(m), 1u, bind_offset(ctx, result), eps};
  rec.dispatch(last, {out(p), out(result)}, mp, 1, uint32_t(n), 1);
}

}  // namespace

int64_t moments_norm_scratch_size(const Tensor& a) {
  // The partial triples, then (backward) the per-sample means of g and g * xhat.
  return 3 * int64_t(a.n()) * partials_per_sample(a) + 2 * int64_t(a.n());
}

void moments_norm_forward(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& ya,
                          const Tensor& yb, const Tensor& stats, const Tensor& scratch, float eps) {
  const char* op = "moments_norm_forward";
  check_pair(op, a, b, ya, yb, stats);
  check_scratch(op, a, scratch);
  Context& ctx = rec.context();
  Tensor p = scratch_slice(scratch, 0, 3 * int64_t(a.n()) * partials_per_sample(a));
  reduce_pairs(rec, 0u, a, b, a, b, p, stats, eps);
  const ApplyGrid grid = apply_grid(a);
  ForwardPC pc{view_pc(ctx, a),         view_pc(ctx, b),     view_pc(ctx, ya),
               view_pc(ctx, yb),        uint32_t(a.c()),     uint32_t(a.shape().hw()),
               bind_offset(ctx, stats), uint32_t(a.numel()), 1.0f / float(a.shape().hw()),
               1.0f / float(a.c())};
  const Kernel& k =
      ctx.kernels().get(engine_shaders()["moments_norm_forward"], 5, {grid.flat ? 1 : 0}, 0b10011);
  rec.dispatch(k, {in_texels(a), in_texels(b), out(ya), out(yb), in_texels(stats)}, pc, grid.x,
               grid.y, grid.z);
}

void moments_norm_backward(Recorder& rec, const Tensor& ga, const Tensor& gb, const Tensor& ya,
                           const Tensor& yb, const Tensor& stats, const Tensor& da,
                           const Tensor& db, bool acc_a, bool acc_b, const Tensor& scratch) {
  const char* op = "moments_norm_backward";
  check_pair(op, ya, yb, ga, gb, stats);
  require(!da.defined() || da.shape() == ya.shape(), op,
          fmt::format("da {} != {}", da.shape().str(), ya.shape().str()));
  require(!db.defined() || db.shape() == ya.shape(), op,
          fmt::format("db {} != {}", db.shape().str(), ya.shape().str()));
  if (!da.defined() && !db.defined()) return;
  check_scratch(op, ya, scratch);
  Context& ctx = rec.context();
  const int64_t np = 3 * int64_t(ya.n()) * partials_per_sample(ya);
  Tensor p = scratch_slice(scratch, 0, np);
  Tensor d = scratch_slice(scratch, np, 2 * int64_t(ya.n()));
  reduce_pairs(rec, 1u, ga, gb, ya, yb, p, d, 0.0f);
  const Tensor& t0 = da.defined() ? da : db;
  const Tensor& t1 = db.defined() ? db : da;
  const ApplyGrid grid = apply_grid(ya);
  BackwardPC pc{view_pc(ctx, ga),        view_pc(ctx, gb),
                view_pc(ctx, ya),        view_pc(ctx, yb),
                view_pc(ctx, t0),        view_pc(ctx, t1),
                uint32_t(ya.c()),        uint32_t(ya.shape().hw()),
                bind_offset(ctx, stats), bind_offset(ctx, d),
                da.defined() ? 1u : 0u,  db.defined() ? 1u : 0u,
                uint32_t(ya.numel()),    1.0f / float(ya.shape().hw()),
                1.0f / float(ya.c())};
  const Kernel& k = ctx.kernels().get(engine_shaders()["moments_norm_backward"], 8,
                                      {acc_a ? 1 : 0, acc_b ? 1 : 0, grid.flat ? 1 : 0}, 0b111111);
  rec.dispatch(k,
               {in_texels(ga), in_texels(gb), in_texels(ya), in_texels(yb), in_texels(stats),
                in_texels(d), Access{t0, da.defined()}, Access{t1, db.defined()}},
               pc, grid.x, grid.y, grid.z);
}

}  // namespace occ::ops

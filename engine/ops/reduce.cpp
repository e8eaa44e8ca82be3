#include "engine/ops/reduce.h"

#include <fmt/format.h>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

constexpr int64_t kK = 16;    // REDUCE_K in shaders/engine/reduce_common.glsl
constexpr uint64_t kPer = 8;  // elements per invocation of reduce_backward.comp (PER)

enum Mode : uint32_t { kSum = 0, kWeighted = 1, kSquares = 2, kNonFinite = 3 };

struct PartialPC {
  uint32_t x_off, x_cs, x_ns, w_off, w_cs, w_ns;
  uint32_t c, hw, chunks, p_off;
};
struct TreePC {
  uint32_t p_off, m, stride;
};
struct FinalPC {
  uint32_t p_off, m, out_off, mode;
  float scale;
};
struct BackwardPC {
  uint32_t g_off, w_off, w_cs, w_ns, dx_off, dx_cs, dx_ns;
  uint32_t c, hw, d_off;
  float scale, eps;
};
struct RatioPC {
  uint32_t d_off, out_off;
  float eps;
};

// How the first pass walks x: as one flat plane when x (and w) are dense, else plane by
// plane (n * c planes of h * w).
struct Layout {
  int64_t planes, hw;
  int64_t partials() const { return planes * ceil_div(hw, kK); }
};
Layout layout(const Tensor& x, const Tensor* w) {
  bool flat = x.contiguous() && (!w || (w->contiguous() && w->c() == x.c()));
  if (flat) return {1, x.numel()};
  return {int64_t(x.n()) * x.c(), x.shape().hw()};
}

void check_scalar(const char* op, const Tensor& t, const char* what) {
  require(t.numel() == 1, op, fmt::format("{} must have 1 element, got {}", what, t.shape().str()));
}

// The first pass of x into `slice` (a view of the scratch with exactly the partials).
void first_pass(Recorder& rec, const char* op, const Tensor& x, const Tensor* w, Mode mode,
                const Tensor& slice) {
  Context& ctx = rec.context();
  Layout L = layout(x, w);
  require(L.planes <= 65535, op, fmt::format("{}: more than 65,535 planes", x.shape().str()));
  require(L.hw < (int64_t(1) << 31), op, "more than 2^31 elements");
  int64_t chunks = ceil_div(L.hw, kK);
  bool flat = L.planes == 1;
  auto vx = view_pc(ctx, x);
  ViewPC vw = w ? view_pc(ctx, *w) : vx;
  if (w && w->c() == 1) vw.cs = 0;  // broadcast over x's channels
  PartialPC pc{vx.off,
               vx.cs,
               vx.ns,
               vw.off,
               vw.cs,
               vw.ns,
               flat ? 1u : uint32_t(x.c()),
               uint32_t(L.hw),
               uint32_t(chunks),
               bind_offset(ctx, slice)};
  const Kernel& k = ctx.kernels().get(engine_shaders()["reduce_partial"], 3, {int32_t(mode)});
  FoldedGroups fg = folded_groups(uint64_t(chunks), 256);
  rec.dispatch(k, {in(x), in(w ? *w : x), out(slice)}, pc, fg.x, uint32_t(L.planes), fg.z);
}

// A group of partial sums still to be reduced into one output scalar.
struct Chain {
  Tensor slice;  // the partials (count = slice.c())
  int64_t m;
  Tensor out;
  uint32_t final_mode;
  float scale;
};

// Reduces every chain to its scalar, level by level across the chains (so independent
// chains share the barriers between levels).
void finish(Recorder& rec, std::vector<Chain>& chains) {
  Context& ctx = rec.context();
  const Kernel& tree = ctx.kernels().get(engine_shaders()["reduce_tree"], 1);
  for (bool more = true; more;) {
    more = false;
    for (Chain& ch : chains) {
      if (ch.m <= kK) continue;
      int64_t stride = ceil_div(ch.m, kK);
      TreePC pc{bind_offset(ctx, ch.slice), uint32_t(ch.m), uint32_t(stride)};
      FoldedGroups fg = folded_groups(uint64_t(stride), 256);
      rec.dispatch(tree, {out(ch.slice)}, pc, fg.x, 1, fg.z);
      ch.m = stride;
      more = true;
    }
  }
  const Kernel& fin = ctx.kernels().get(engine_shaders()["reduce_final"], 2);
  for (Chain& ch : chains) {
    FinalPC pc{bind_offset(ctx, ch.slice), uint32_t(ch.m), bind_offset(ctx, ch.out), ch.final_mode,
               ch.scale};
    rec.dispatch(fin, {in(ch.slice), out(ch.out)}, pc, 1);
  }
}

void check_scratch(const char* op, const Tensor& scratch, int64_t need) {
  require(scratch.contiguous(), op, "scratch must be contiguous");
  require(
      scratch.numel() >= need, op,
      fmt::format("scratch of {} floats, needs {} (reduce_scratch_size)", scratch.numel(), need));
}

// One tensor (optionally weighted) to one scalar.
void reduce_one(Recorder& rec, const char* op, const Tensor& x, const Tensor* w, Mode mode,
                const Tensor& out, const Tensor& scratch, float scale) {
  check_scalar(op, out, "out");
  require(x.numel() > 0, op, "empty input");
  int64_t m = layout(x, w).partials();
  check_scratch(op, scratch, m);
  Tensor slice = scratch_slice(scratch, 0, m);
  first_pass(rec, op, x, w, mode, slice);
  std::vector<Chain> chains{{slice, m, out, 0u, scale}};
  finish(rec, chains);
}

// Several tensors into one scalar: their first passes fill consecutive ranges of scratch,
// then one chain reduces the whole range.
void reduce_list(Recorder& rec, const char* op, const std::vector<Tensor>& xs, Mode mode,
                 const Tensor& out, const Tensor& scratch, uint32_t final_mode) {
  check_scalar(op, out, "out");
  require(!xs.empty(), op, "no tensors");
  int64_t total = 0;
  for (const Tensor& x : xs) total += layout(x, nullptr).partials();
  check_scratch(op, scratch, total);
  int64_t off = 0;
  for (const Tensor& x : xs) {
    if (x.numel() == 0) continue;
    int64_t m = layout(x, nullptr).partials();
    first_pass(rec, op, x, nullptr, mode, scratch_slice(scratch, off, m));
    off += m;
  }
  if (off == 0) {  // only empty tensors: the sum is 0 (and everything is finite)
    rec.fill(out, final_mode == 1 ? 1.0f : 0.0f);
    return;
  }
  std::vector<Chain> chains{{scratch_slice(scratch, 0, off), off, out, final_mode, 1.0f}};
  finish(rec, chains);
}

void backward(Recorder& rec, const char* op, const Tensor& g, const Tensor* w, const Tensor& dx,
              float scale, bool accumulate, const Tensor* wsum = nullptr, float eps = 0) {
  check_scalar(op, g, "the gradient g");
  require(int64_t(dx.n()) * dx.c() <= 65535, op, "more than 65,535 planes (n * c)");
  Context& ctx = rec.context();
  auto vd = view_pc(ctx, dx);
  ViewPC vw = w ? view_pc(ctx, *w) : vd;
  if (w && w->c() == 1) vw.cs = 0;
  BackwardPC pc{bind_offset(ctx, g),
                vw.off,
                vw.cs,
                vw.ns,
                vd.off,
                vd.cs,
                vd.ns,
                uint32_t(dx.c()),
                uint32_t(dx.shape().hw()),
                wsum ? bind_offset(ctx, *wsum) : 0u,
                scale,
                eps};
  const Kernel& k = ctx.kernels().get(engine_shaders()["reduce_backward"], 4,
                                      {w ? 1 : 0, accumulate ? 1 : 0, wsum ? 1 : 0});
  FoldedGroups fg = folded_groups((uint64_t(dx.shape().hw()) + kPer - 1) / kPer, 256);
  rec.dispatch(k, {in(g), in(w ? *w : g), out(dx), in(wsum ? *wsum : g)}, pc, fg.x,
               uint32_t(dx.n() * dx.c()), fg.z);
}

void check_weight(const char* op, const Tensor& x, const Tensor& w) {
  require(w.n() == x.n() && w.h() == x.h() && w.w() == x.w() && (w.c() == x.c() || w.c() == 1), op,
          fmt::format("weight {} does not match {} (or broadcast 1 channel)", w.shape().str(),
                      x.shape().str()));
}

}  // namespace

int64_t reduce_scratch_size(const Tensor& x) {
  // The plane-by-plane layout needs at least as many partials as the flat one.
  return std::max<int64_t>(1, int64_t(x.n()) * x.c() * ceil_div(x.shape().hw(), kK));
}

int64_t reduce_scratch_size(const std::vector<Tensor>& xs) {
  int64_t s = 0;
  for (const Tensor& x : xs) s += reduce_scratch_size(x);
  return s;
}

void sum(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch) {
  reduce_one(rec, "sum", x, nullptr, kSum, out, scratch, 1.0f);
}

void mean(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch) {
  reduce_one(rec, "mean", x, nullptr, kSum, out, scratch, float(1.0 / double(x.numel())));
}

void weighted_sum(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& out,
                  const Tensor& scratch) {
  check_weight("weighted_sum", x, w);
  reduce_one(rec, "weighted_sum", x, &w, kWeighted, out, scratch, 1.0f);
}

void weighted_mean(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& out,
                   const Tensor& wsum, const Tensor& scratch, float eps) {
  const char* op = "weighted_mean";
  check_weight(op, x, w);
  check_scalar(op, out, "out");
  check_scalar(op, wsum, "wsum");
  require(x.numel() > 0, op, "empty input");
  int64_t mx = layout(x, &w).partials(), mw = layout(w, nullptr).partials();
  check_scratch(op, scratch, mx + mw);
  Tensor sx = scratch_slice(scratch, 0, mx), sw = scratch_slice(scratch, mx, mw);
  first_pass(rec, op, x, &w, kWeighted, sx);
  first_pass(rec, op, w, nullptr, kSum, sw);
  std::vector<Chain> chains{{sx, mx, out, 0u, 1.0f}, {sw, mw, wsum, 0u, 1.0f}};
  finish(rec, chains);
  Context& ctx = rec.context();
  RatioPC pc{bind_offset(ctx, wsum), bind_offset(ctx, out), eps};
  rec.dispatch(ctx.kernels().get(engine_shaders()["reduce_ratio"], 2), {in(wsum), occ::out(out)},
               pc, 1);
}

void sum_per_sample(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch) {
  const char* op = "sum_per_sample";
  require(out.shape() == Shape{x.n(), 1, 1, 1} && out.contiguous(), op,
          fmt::format("out must be {}x1x1x1, got {}", x.n(), out.shape().str()));
  require(x.numel() > 0, op, "empty input");
  int64_t total = 0;
  for (int n = 0; n < x.n(); ++n) total += layout(x.batch(n, 1), nullptr).partials();
  check_scratch(op, scratch, total);
  std::vector<Chain> chains;
  int64_t off = 0;
  for (int n = 0; n < x.n(); ++n) {
    Tensor xn = x.batch(n, 1);
    int64_t m = layout(xn, nullptr).partials();
    Tensor slice = scratch_slice(scratch, off, m);
    first_pass(rec, op, xn, nullptr, kSum, slice);
    chains.push_back({slice, m, out.batch(n, 1), 0u, 1.0f});
    off += m;
  }
  finish(rec, chains);
}

void sum_squares(Recorder& rec, const std::vector<Tensor>& xs, const Tensor& out,
                 const Tensor& scratch) {
  reduce_list(rec, "sum_squares", xs, kSquares, out, scratch, 0u);
}

void all_finite(Recorder& rec, const std::vector<Tensor>& xs, const Tensor& out,
                const Tensor& scratch) {
  reduce_list(rec, "all_finite", xs, kNonFinite, out, scratch, 1u);
}

void sum_backward(Recorder& rec, const Tensor& g, const Tensor& dx, bool accumulate) {
  backward(rec, "sum_backward", g, nullptr, dx, 1.0f, accumulate);
}

void mean_backward(Recorder& rec, const Tensor& g, const Tensor& dx, bool accumulate) {
  backward(rec, "mean_backward", g, nullptr, dx, float(1.0 / double(dx.numel())), accumulate);
}

void weighted_sum_backward(Recorder& rec, const Tensor& g, const Tensor& w, const Tensor& dx,
                           bool accumulate) {
  check_weight("weighted_sum_backward", dx, w);
  backward(rec, "weighted_sum_backward", g, &w, dx, 1.0f, accumulate);
}

void weighted_mean_backward(Recorder& rec, const Tensor& g, const Tensor& w, const Tensor& wsum,
                            const Tensor& dx, bool accumulate, float eps) {
  check_weight("weighted_mean_backward", dx, w);
  check_scalar("weighted_mean_backward", wsum, "wsum");
  backward(rec, "weighted_mean_backward", g, &w, dx, 1.0f, accumulate, &wsum, eps);
}

}  // namespace occ::ops

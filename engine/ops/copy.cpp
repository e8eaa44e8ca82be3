#include "engine/ops/copy.h"

#include <fmt/format.h>

#include <algorithm>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

constexpr uint32_t kPer = 8;             // pixels per invocation: PER in the shaders
constexpr int64_t kMaxRunIters = 50000;  // lavapipe's loop limit is 65,535

struct WindowPC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t c, hi, wi, ho, wo;
  int32_t oy, ox;
};

void check(const char* op, Shape in, Shape out) {
  require(in.n == out.n && in.c == out.c, op,
          fmt::format("{} and {} differ in batch or channels", in.str(), out.str()));
  require(int64_t(in.n) * in.c <= 65535, op, "more than 65,535 planes (n * c)");
}

// The longest run of window indices that read one input index (copy_window_backward's
// run()): 1 inside, the replicated stretch at either end.
int64_t longest_run(int in, int out, int o) {
  int64_t first = std::min<int64_t>(out - 1, -int64_t(o)) + 1;              // r + o <= 0
  int64_t last = int64_t(out) - std::max<int64_t>(0, int64_t(in) - 1 - o);  // r + o >= in - 1
  return std::max<int64_t>({1, first, last});
}

WindowPC make_pc(Context& ctx, const Tensor& a, const Tensor& b, Shape in, Shape out, int y0,
                 int x0) {
  auto va = view_pc(ctx, a), vb = view_pc(ctx, b);
  return {va.off,
          va.cs,
          va.ns,
          vb.off,
          vb.cs,
          vb.ns,
          uint32_t(in.c),
          uint32_t(in.h),
          uint32_t(in.w),
          uint32_t(out.h),
          uint32_t(out.w),
          y0,
          x0};
}

void window_fwd(Recorder& rec, const char* op, const Tensor& x, const Tensor& y, int y0, int x0,
                bool accumulate) {
  check(op, x.shape(), y.shape());
  if (x.numel() == 0 || y.numel() == 0) {
    require(y.numel() == 0, op, "an empty input for a non-empty output");
    return;
  }
  Context& ctx = rec.context();
  WindowPC pc = make_pc(ctx, x, y, x.shape(), y.shape(), y0, x0);
  const Kernel& k = ctx.kernels().get(engine_shaders()["copy_window"], 2, {accumulate ? 1 : 0});
  FoldedGroups fg = folded_groups(uint64_t(y.h()) * ((y.w() + kPer - 1) / kPer), 256);
  rec.dispatch(k, {in(x), out(y)}, pc, fg.x, uint32_t(y.n() * y.c()), fg.z);
}

void window_bwd(Recorder& rec, const char* op, const Tensor& dy, const Tensor& dx, int y0, int x0,
                bool accumulate) {
  check(op, dx.shape(), dy.shape());
  if (dx.numel() == 0) return;
  require(dy.numel() > 0, op, "an empty gradient for a non-empty input");
  int64_t iters = longest_run(dx.h(), dy.h(), y0) * (longest_run(dx.w(), dy.w(), x0) + 1);
  // PER pixels an invocation unless their runs together would approach the loop limit.
  uint32_t per = iters * kPer <= kMaxRunIters ? kPer : 1;
  require(iters <= kMaxRunIters, op,
          fmt::format("a replicated run of {} iterations per pixel ({} -> {}) exceeds {}", iters,
                      dx.shape().str(), dy.shape().str(), kMaxRunIters));
  Context& ctx = rec.context();
  WindowPC pc = make_pc(ctx, dy, dx, dx.shape(), dy.shape(), y0, x0);
  const Kernel& k = ctx.kernels().get(engine_shaders()["copy_window_backward"], 2,
                                      {int32_t(per), accumulate ? 1 : 0});
  FoldedGroups fg = folded_groups(uint64_t(dx.h()) * ((dx.w() + per - 1) / per), 256);
  rec.dispatch(k, {in(dy), out(dx)}, pc, fg.x, uint32_t(dx.n() * dx.c()), fg.z);
}

void check_crop(const char* op, Shape big, Shape small, int y0, int x0) {
  require(y0 >= 0 && x0 >= 0 && y0 + small.h <= big.h && x0 + small.w <= big.w, op,
          fmt::format("window {}x{} at ({}, {}) outside {}", small.h, small.w, y0, x0, big.str()));
}

}  // namespace

void copy(Recorder& rec, const Tensor& src, const Tensor& dst, bool accumulate) {
  require(src.shape() == dst.shape(), "copy",
          fmt::format("source {} != destination {}", src.shape().str(), dst.shape().str()));
  window_fwd(rec, "copy", src, dst, 0, 0, accumulate);
}

void pad_replicate(Recorder& rec, const Tensor& x, const Tensor& y) {
  require(y.h() >= x.h() && y.w() >= x.w(), "pad_replicate",
          fmt::format("output {} smaller than input {}", y.shape().str(), x.shape().str()));
  window_fwd(rec, "pad_replicate", x, y, 0, 0, false);
}

void pad_replicate_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate) {
  require(dy.h() >= dx.h() && dy.w() >= dx.w(), "pad_replicate_backward",
          fmt::format("gradient {} smaller than input {}", dy.shape().str(), dx.shape().str()));
  window_bwd(rec, "pad_replicate_backward", dy, dx, 0, 0, accumulate);
}

void crop(Recorder& rec, const Tensor& x, const Tensor& y, int y0, int x0) {
  check_crop("crop", x.shape(), y.shape(), y0, x0);
  window_fwd(rec, "crop", x, y, y0, x0, false);
}

void crop_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate, int y0,
                   int x0) {
  check_crop("crop_backward", dx.shape(), dy.shape(), y0, x0);
  window_bwd(rec, "crop_backward", dy, dx, y0, x0, accumulate);
}

void window(Recorder& rec, const Tensor& x, const Tensor& y, int y0, int x0, bool accumulate) {
  window_fwd(rec, "window", x, y, y0, x0, accumulate);
}

void window_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, int y0, int x0,
                     bool accumulate) {
  window_bwd(rec, "window_backward", dy, dx, y0, x0, accumulate);
}

}  // namespace occ::ops

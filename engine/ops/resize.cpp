#include "engine/ops/resize.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "engine/ops/grid.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

struct ResizePC {
  uint32_t a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint32_t c, hi, wi, ho, wo;
  float ratio_y, ratio_x, scale0, scale1;
};

constexpr uint32_t kPer = 8;       // outputs (inputs, backward) per invocation: PER in the shaders
constexpr double kMaxFactor = 64;  // backward window bound (see window_len)
constexpr int64_t kMaxWindowIters = 50000;  // lavapipe's loop limit is 65,535

struct Geometry {
  double fy, fx;  // output pixels per input pixel
};

Geometry geometry(const char* op, Shape in, Shape out, bool flow, ResizeScale scale) {
  require(in.n == out.n && in.c == out.c, op,
          fmt::format("input {} and output {} differ in batch or channels", in.str(), out.str()));
  require(in.numel() > 0 && out.numel() > 0, op, "empty tensor");
  require(!flow || in.c == 2, op, fmt::format("flow mode needs 2 channels, got {}", in.c));
  Geometry g{scale.y > 0 ? scale.y : double(out.h) / in.h,
             scale.x > 0 ? scale.x : double(out.w) / in.w};
  require(
      g.fy >= 1 / kMaxFactor && g.fy <= kMaxFactor && g.fx >= 1 / kMaxFactor && g.fx <= kMaxFactor,
      op, fmt::format("scale factors {} x {} outside [1/64, 64]", g.fy, g.fx));
  require(int64_t(out.n) * out.c <= 65535, op, "more than 65,535 planes (n * c)");
  return g;
}

// Longest output window one input pixel gathers along an axis (resize_backward.comp's
// window(): about 2 * factor + 1, bounded here by 2 * factor + 5, or the whole clamped tail
// past the input's end).
int64_t window_len(int in, int out, double factor) {
  double ratio = 1 / factor;
  int64_t inner = int64_t(std::ceil(2 * factor)) + 5;
  int64_t lo_last = std::max<int64_t>(0, int64_t(std::floor((in - 1.5) / ratio - 0.5)) - 1);
  return std::min<int64_t>(out, std::max(inner, out - lo_last));
}

ResizePC make_pc(Context& ctx, const Tensor& a, const Tensor& b, Shape in, Shape out, Geometry g,
                 bool flow) {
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
          float(1 / g.fy),
          float(1 / g.fx),
          flow ? float(g.fx) : 1.0f,
          flow ? float(g.fy) : 1.0f};
}

}  // namespace

void resize(Recorder& rec, const Tensor& x, const Tensor& y, bool flow, ResizeScale scale) {
  Geometry g = geometry("resize", x.shape(), y.shape(), flow, scale);
  Context& ctx = rec.context();
  ResizePC pc = make_pc(ctx, x, y, x.shape(), y.shape(), g, flow);
  const Kernel& k = ctx.kernels().get(engine_shaders()["resize_forward"], 2);
  FoldedGroups fg = folded_groups(uint64_t(y.h()) * ((y.w() + kPer - 1) / kPer), 256);
  rec.dispatch(k, {in(x), out(y)}, pc, fg.x, uint32_t(y.n() * y.c()), fg.z);
}

void resize_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate, bool flow,
                     ResizeScale scale) {
  const char* op = "resize_backward";
  Geometry g = geometry(op, dx.shape(), dy.shape(), flow, scale);
  int64_t iters = window_len(dx.h(), dy.h(), g.fy) * (window_len(dx.w(), dy.w(), g.fx) + 1);
  // PER pixels an invocation unless their windows together would approach the loop limit.
  uint32_t per = iters * kPer <= kMaxWindowIters ? kPer : 1;
  require(iters <= kMaxWindowIters, op,
          fmt::format("a gather window of {} iterations per pixel ({} -> {}) exceeds {}", iters,
                      dx.shape().str(), dy.shape().str(), kMaxWindowIters));
  Context& ctx = rec.context();
  ResizePC pc = make_pc(ctx, dy, dx, dx.shape(), dy.shape(), g, flow);
  const Kernel& k =
      ctx.kernels().get(engine_shaders()["resize_backward"], 2, {int32_t(per), accumulate ? 1 : 0});
  FoldedGroups fg = folded_groups(uint64_t(dx.h()) * ((dx.w() + per - 1) / per), 256);
  rec.dispatch(k, {in(dy), out(dx)}, pc, fg.x, uint32_t(dx.n() * dx.c()), fg.z);
}

}  // namespace occ::ops

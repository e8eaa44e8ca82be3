#include "viz/flow_color.h"

#include <fmt/format.h>

#include <cmath>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::viz {
namespace {

struct FlowColorPC {
  uint32_t f_off, f_cs, f_ns;
  uint32_t m_off, m_ns;
  uint32_t y_off, y_cs, y_ns;
  uint32_t n, hw, has_mask;
  float inv_max;
};

}  // namespace

void flow_color(Recorder& rec, const Tensor& flow, const Tensor& valid, const Tensor& rgb,
                float max_flow) {
  const char* op = "flow_color";
  const Shape& s = flow.shape();
  ops::require(s.c == 2, op, fmt::format("flow must have 2 channels, got {}", s.str()));
  ops::require(rgb.shape() == Shape{s.n, 3, s.h, s.w}, op,
               fmt::format("output {} != {}x3x{}x{}", rgb.shape().str(), s.n, s.h, s.w));
  bool has_mask = valid.defined();
  if (has_mask)
    ops::require(valid.shape() == Shape{s.n, 1, s.h, s.w}, op,
                 fmt::format("valid mask {} != {}x1x{}x{}", valid.shape().str(), s.n, s.h, s.w));
  ops::require(std::isfinite(max_flow) && max_flow >= kMinMaxFlow && max_flow <= kMaxMaxFlow, op,
               fmt::format("max_flow {} outside [{}, {}]", max_flow, kMinMaxFlow, kMaxMaxFlow));
  // inv_max: one IEEE float division, as reference/flow_color_ref.cpp computes it.
  Context& ctx = rec.context();
  const Tensor& m = has_mask ? valid : flow;  // bound but unread without a mask
  auto vf = ops::view_pc(ctx, flow), vm = ops::view_pc(ctx, m), vy = ops::view_pc(ctx, rgb);
  FlowColorPC pc{vf.off,
                 vf.cs,
                 vf.ns,
                 vm.off,
                 vm.ns,
                 vy.off,
                 vy.cs,
                 vy.ns,
                 uint32_t(s.n),
                 uint32_t(s.hw()),
                 has_mask ? 1u : 0u,
                 1.0f / max_flow};
  const Kernel& k = ctx.kernels().get(viz_shaders()["flow_color"], 3);
  rec.dispatch(k, {in(flow), in(m), out(rgb)}, pc, ops::groups(uint64_t(s.n) * s.hw(), 256));
}

}  // namespace occ::viz

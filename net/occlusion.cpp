#include "net/occlusion.h"

#include <fmt/format.h>

#include <stdexcept>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::net {

OcclusionMasks occlusion_masks(Graph& g, Value flow2n, float alpha1, float alpha2) {
  const Shape s = g.shape(flow2n);
  if (s.c != 2 || s.n <= 0 || s.n % 2)
    throw std::invalid_argument(
        fmt::format("occlusion_masks: flow {} must be 2N x 2 x H x W", s.str()));
  const Shape ms{s.n, 1, s.h, s.w};
  OcclusionMasks m{g.tensor(ms, "occlusion"), g.tensor(ms, "occlusion_in_frame")};
  OpDef op;
  op.name = "occlusion_masks";
  op.inputs = {g.stop_gradient(flow2n)};
  op.outputs = {m.occ, m.occ_in_frame};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    occlusion_masks(rec, io.in(0), alpha1, alpha2, io.out(0), io.out(1));
  };
  g.add(std::move(op));  // no backward: no gradient flows through the masks
  return m;
}

void occlusion_masks(Recorder& rec, const Tensor& flow, float alpha1, float alpha2,
                     const Tensor& occ, const Tensor& occ_in_frame) {
  using ops::require;
  const char* op = "occlusion_masks";
  const Shape& s = flow.shape();
  require(s.c == 2 && s.n % 2 == 0 && s.n > 0, op,
          fmt::format("flow {} must be 2N x 2 x H x W", s.str()));
  const Shape ms{s.n, 1, s.h, s.w};
  require(occ.shape() == ms && occ_in_frame.shape() == ms, op,
          fmt::format("masks {} / {} must be {}", occ.shape().str(), occ_in_frame.shape().str(),
                      ms.str()));
  Context& ctx = rec.context();
  const auto vf = ops::view_pc(ctx, flow), vm = ops::view_pc(ctx, occ),
             vo = ops::view_pc(ctx, occ_in_frame);
  struct {
    uint32_t f_off, f_cs, f_ns, m_off, m_ns, mo_off, mo_ns;
    uint32_t half_n, h, w;
    float alpha1, alpha2;
  } pc{vf.off,        vf.cs,         vf.ns,  vm.off, vm.ns, vo.off, vo.ns, uint32_t(s.n / 2),
       uint32_t(s.h), uint32_t(s.w), alpha1, alpha2};
  rec.dispatch(ctx.kernels().get(net_shaders()["occlusion_masks"], 3),
               {in(flow), out(occ), out(occ_in_frame)}, pc,
               ops::groups(uint64_t(s.n) * s.hw(), 256));
}

}  // namespace occ::net

#include "net/occlusion.h"

#include <fmt/format.h>

#include "engine/ops/loss_terms.h"

namespace occ::net {

Value occlusion_mask(Graph& g, Value flow2n, float alpha1, float alpha2) {
  const Shape s = g.shape(flow2n);
  if (s.c != 2 || s.n % 2)
    throw std::invalid_argument(
        fmt::format("occlusion_mask: flow {} must be 2N x 2 x H x W", s.str()));
  Shape ms{s.n, 1, s.h, s.w};
  Value occ = g.tensor(ms, "occlusion"), in_frame = g.tensor(ms, "occlusion_in_frame");
  OpDef op;
  op.name = "occlusion_mask";
  op.inputs = {g.stop_gradient(flow2n)};
  op.outputs = {occ, in_frame};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    ops::occlusion_masks(rec, io.in(0), alpha1, alpha2, io.out(0), io.out(1));
  };
  g.add(std::move(op));  // no backward: no gradient flows through M (SPEC §2.3)
  return occ;
}

}  // namespace occ::net

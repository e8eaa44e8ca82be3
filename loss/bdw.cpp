#include "loss/bdw.h"

#include <fmt/format.h>

#include <stdexcept>

#include "engine/ops/warp.h"

namespace occ::loss {

BdwResult bdw(Graph& g, Value raw, Value flow, Value p0) {
  const Shape rs = g.shape(raw), fs = g.shape(flow);
  if (fs.c != 2 || fs.n != rs.n || g.shape(p0).numel() != 2 * int64_t(rs.n))
    throw std::invalid_argument(fmt::format("loss::bdw: raw {}, flow {}, p0 {} do not fit",
                                            rs.str(), fs.str(), g.shape(p0).str()));
  BdwResult r;
  r.warped = g.tensor(Shape{rs.n, rs.c, fs.h, fs.w}, "bdw");
  r.valid = g.tensor(Shape{rs.n, 1, fs.h, fs.w}, "bdw.valid");
  OpDef op;
  op.name = "bdw";
  op.inputs = {g.stop_gradient(raw), flow, g.stop_gradient(p0)};
  op.outputs = {r.warped, r.valid};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    ops::warp_window_forward(rec, io.in(0), io.in(1), io.in(2), io.out(0), io.out(1));
  };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    if (io.needs_grad(1))
      ops::warp_window_backward(rec, io.grad_out(0), io.in(0), io.in(1), io.in(2), io.grad_in(1),
                                io.accumulate(1));
  };
  g.add(std::move(op));
  return r;
}

}  // namespace occ::loss

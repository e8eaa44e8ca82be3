// nn:: wrappers of the warps and the reductions.
#include <fmt/format.h>

#include "engine/nn/nn.h"
#include "engine/ops/reduce.h"
#include "engine/ops/warp.h"

namespace occ::nn {

Value warp(Graph& g, Value x, Value flow) {
  const Shape xs = g.shape(x), fs = g.shape(flow);
  if (fs.c != 2 || fs.n != xs.n || fs.h != xs.h || fs.w != xs.w)
    throw std::invalid_argument(
        fmt::format("nn::warp: flow {} does not match input {}", fs.str(), xs.str()));
  Value y = g.tensor(xs, "warp");
  OpDef op;
  op.name = "warp";
  op.inputs = {x, flow};
  op.outputs = {y};
  op.backward_scratch = {Shape{1, 1, 1, int(ops::warp_backward_scratch_elems(xs))}};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    ops::warp_forward(rec, io.in(0), io.in(1), io.out(0));
  };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    Tensor dx = io.needs_grad(0) ? io.grad_in(0) : Tensor();
    Tensor df = io.needs_grad(1) ? io.grad_in(1) : Tensor();
    ops::warp_backward(rec, io.grad_out(0), io.in(0), io.in(1), dx, df, io.accumulate(0),
                       io.accumulate(1), dx.defined() ? io.scratch(0) : Tensor());
  };
  g.add(std::move(op));
  return y;
}

static Value reduce_op(Graph& g, Value x, bool mean) {
  Value y = g.tensor(Shape{1, 1, 1, 1}, mean ? "mean" : "sum");
  int64_t scratch = 0;
  {
    // The scratch size depends only on the element count.
    Shape s = g.shape(x);
    Tensor probe(nullptr, 0, s);
    scratch = ops::reduce_scratch_size(probe);
  }
  OpDef op;
  op.name = mean ? "mean" : "sum";
  op.inputs = {x};
  op.outputs = {y};
  op.forward_scratch = {Shape{1, 1, 1, int(std::max<int64_t>(1, scratch))}};
  op.forward = [mean](Recorder& rec, const NodeIO& io) {
    if (mean)
      ops::mean(rec, io.in(0), io.out(0), io.scratch(0));
    else
      ops::sum(rec, io.in(0), io.out(0), io.scratch(0));
  };
  op.backward = [mean](Recorder& rec, const NodeIO& io) {
    if (mean)
      ops::mean_backward(rec, io.grad_out(0), io.grad_in(0), io.accumulate(0));
    else
      ops::sum_backward(rec, io.grad_out(0), io.grad_in(0), io.accumulate(0));
  };
  g.add(std::move(op));
  return y;
}

Value sum(Graph& g, Value x) {
  return reduce_op(g, x, false);
}
Value mean(Graph& g, Value x) {
  return reduce_op(g, x, true);
}

}  // namespace occ::nn

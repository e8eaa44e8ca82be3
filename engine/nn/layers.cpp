// nn:: wrappers of the convolution, correlation, resize and pooling ops.
#include <fmt/format.h>

#include "engine/nn/nn.h"
#include "engine/ops/correlation.h"
#include "engine/ops/elementwise.h"
#include "engine/ops/moments_norm.h"
#include "engine/ops/pool.h"
#include "engine/ops/resize.h"

namespace occ::nn {

// x is packed into a mirror of its own (where the kernels allow), which the weight
// gradient reads again instead of packing x a second time.
Value conv2d(Graph& g, Value x, Value w, Value b, const ops::Conv2dParams& p, Value y) {
  return DenseInput(g, x, p).conv2d(g.shape(x).c, w, b, p, y);
}

Value detail::conv2d(Graph& g, Value x, Value w, Value b, const ops::Conv2dParams& p, Value y,
                     Value mirror) {
  const Shape xs = g.shape(x), ws = g.shape(w);
  int cout = ws.n;
  if (ws.c != xs.c || ws.h != p.k || ws.w != p.k)
    throw std::invalid_argument(
        fmt::format("nn::conv2d: weight {} does not fit input {} (k={})", ws.str(), xs.str(), p.k));
  Shape ys{xs.n, cout, p.out_size(xs.h), p.out_size(xs.w)};
  if (!y.valid()) y = g.tensor(ys, "conv");
  if (!(g.shape(y) == ys))
    throw std::invalid_argument(fmt::format("nn::conv2d: output view {} but the conv gives {}",
                                            g.shape(y).str(), ys.str()));
  const bool m = mirror.valid();
  OpDef op;
  op.name = "conv2d";
  op.inputs = {x, w, b};
  if (m) op.inputs.push_back(g.stop_gradient(mirror));  // read, never differentiated
  op.outputs = {y};
  auto floats = [](size_t n) { return Shape{1, 1, 1, int(std::max<size_t>(1, n))}; };
  // The context's tuning, taken once: the scratch sizes and the recording agree.
  const ops::Conv2dTuning t = ops::conv2d_tuning(g.context());
  op.forward_scratch = {floats(ops::conv2d_forward_scratch_floats(xs, cout, p, t, m))};
  op.backward_scratch = {floats(ops::conv2d_backward_scratch_floats(xs, cout, p, t, m))};
  auto mirror_of = [m](const NodeIO& io) { return m ? io.in(3) : Tensor{}; };
  op.forward = [p, t, mirror_of](Recorder& rec, const NodeIO& io) {
    ops::conv2d_forward(rec, io.in(0), io.in(1), io.in(2), io.out(0), p, t, io.scratch(0),
                        mirror_of(io));
  };
  op.backward = [p, t, mirror_of](Recorder& rec, const NodeIO& io) {
    if (io.needs_grad(1) != io.needs_grad(2) ||
        (io.needs_grad(1) && io.accumulate(1) != io.accumulate(2)))
      throw std::logic_error("nn::conv2d: weight and bias gradients must be written together");
    const bool dw = io.needs_grad(1);
    ops::conv2d_backward(rec, io.grad_out(0), io.out(0), io.in(0), io.in(1), io.grad_in(0),
                         dw ? io.grad_in(1) : Tensor{}, dw ? io.grad_in(2) : Tensor{}, p, t,
                         io.needs_grad(0) && io.accumulate(0), dw && io.accumulate(1),
                         io.scratch(0), mirror_of(io));
  };
  g.add(std::move(op));
  return y;
}

Value correlation(Graph& g, Value fa, Value fb, int radius, bool lrelu, Value y) {
  const Shape s = g.shape(fa);
  if (!(g.shape(fb) == s))
    throw std::invalid_argument(
        fmt::format("nn::correlation: features {} and {} differ", s.str(), g.shape(fb).str()));
  int d = 2 * radius + 1;
  Shape ys{s.n, d * d, s.h, s.w};
  if (!y.valid()) y = g.tensor(ys, "correlation");
  if (!(g.shape(y) == ys))
    throw std::invalid_argument("nn::correlation: output view has the wrong shape");
  OpDef op;
  op.name = "correlation";
  op.inputs = {fa, fb};
  op.outputs = {y};
  op.forward = [radius, lrelu](Recorder& rec, const NodeIO& io) {
    ops::correlation_forward(rec, io.in(0), io.in(1), io.out(0), radius, lrelu);
  };
  op.backward = [radius, lrelu](Recorder& rec, const NodeIO& io) {
    // One dispatch writes both gradients, so both must agree on accumulating; otherwise
    // split into two dispatches.
    Tensor da = io.needs_grad(0) ? io.grad_in(0) : Tensor();
    Tensor db = io.needs_grad(1) ? io.grad_in(1) : Tensor();
    if (da.defined() && db.defined() && io.accumulate(0) != io.accumulate(1)) {
      ops::correlation_backward(rec, io.grad_out(0), io.out(0), io.in(0), io.in(1), da, Tensor(),
                                radius, lrelu, io.accumulate(0));
      ops::correlation_backward(rec, io.grad_out(0), io.out(0), io.in(0), io.in(1), Tensor(), db,
                                radius, lrelu, io.accumulate(1));
      return;
    }
    bool acc = da.defined() ? io.accumulate(0) : io.accumulate(1);
    ops::correlation_backward(rec, io.grad_out(0), io.out(0), io.in(0), io.in(1), da, db, radius,
                              lrelu, acc);
  };
  g.add(std::move(op));
  return y;
}

std::pair<Value, Value> moments_norm(Graph& g, Value a, Value b) {
  const Shape s = g.shape(a);
  if (!(g.shape(b) == s))
    throw std::invalid_argument(
        fmt::format("nn::moments_norm: maps {} and {} differ", s.str(), g.shape(b).str()));
  OpDef op;
  op.name = "moments_norm";
  op.inputs = {a, b};
  Value ya = g.tensor(s, "moments_norm.a"), yb = g.tensor(s, "moments_norm.b");
  Value stats = g.tensor(Shape{s.n, 2, 1, 1}, "moments_norm.stats");
  op.outputs = {ya, yb, stats};
  const int64_t need = ops::moments_norm_scratch_size(Tensor(nullptr, 0, s));  // shape only
  op.forward_scratch = {Shape{1, 1, 1, int(need)}};
  op.backward_scratch = {Shape{1, 1, 1, int(need)}};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    ops::moments_norm_forward(rec, io.in(0), io.in(1), io.out(0), io.out(1), io.out(2),
                              io.scratch(0));
  };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    ops::moments_norm_backward(rec, io.grad_out(0), io.grad_out(1), io.out(0), io.out(1), io.out(2),
                               io.needs_grad(0) ? io.grad_in(0) : Tensor(),
                               io.needs_grad(1) ? io.grad_in(1) : Tensor(), io.accumulate(0),
                               io.accumulate(1), io.scratch(0));
  };
  g.add(std::move(op));
  return {ya, yb};
}

static Value resize_op(Graph& g, Value x, Shape ys, bool flow, ops::ResizeScale scale,
                       const char* name) {
  Value y = g.tensor(ys, name);
  OpDef op;
  op.name = name;
  op.inputs = {x};
  op.outputs = {y};
  op.forward = [flow, scale](Recorder& rec, const NodeIO& io) {
    ops::resize(rec, io.in(0), io.out(0), flow, scale);
  };
  op.backward = [flow, scale](Recorder& rec, const NodeIO& io) {
    ops::resize_backward(rec, io.grad_out(0), io.grad_in(0), io.accumulate(0), flow, scale);
  };
  g.add(std::move(op));
  return y;
}

Value resize(Graph& g, Value x, int out_h, int out_w, bool flow) {
  Shape s = g.shape(x);
  return resize_op(g, x, Shape{s.n, s.c, out_h, out_w}, flow, {}, "resize");
}

Value upsample(Graph& g, Value x, int factor, int out_h, int out_w, bool flow) {
  Shape s = g.shape(x);
  return resize_op(g, x, Shape{s.n, s.c, out_h, out_w}, flow, {double(factor), double(factor)},
                   "upsample");
}

Value avgpool2x2(Graph& g, Value x) {
  Value y = g.tensor(ops::avgpool2x2_shape(g.shape(x)), "avgpool");
  OpDef op;
  op.name = "avgpool2x2";
  op.inputs = {x};
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) { ops::avgpool2x2(rec, io.in(0), io.out(0)); };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    ops::avgpool2x2_backward(rec, io.grad_out(0), io.grad_in(0), io.accumulate(0));
  };
  g.add(std::move(op));
  return y;
}

Value zeros(Graph& g, Shape s, Value y) {
  if (!y.valid()) y = g.tensor(s, "zeros");
  OpDef op;
  op.name = "zeros";
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) { ops::fill(rec, io.out(0), 0.0f); };
  g.add(std::move(op));
  return y;
}

}  // namespace occ::nn

// nn:: elementwise ops with their backward passes.
#include "engine/ops/elementwise.h"

#include <fmt/format.h>

#include "engine/nn/nn.h"

namespace occ::nn {

Value axpby(Graph& g, Value a, float alpha, Value b, float beta, const std::string& name, Value y) {
  if (!(g.shape(a) == g.shape(b)))
    throw std::invalid_argument(
        fmt::format("nn::{}: shapes {} and {} differ", name, g.shape(a).str(), g.shape(b).str()));
  if (!y.valid()) y = g.tensor(g.shape(a), name);
  if (!(g.shape(y) == g.shape(a)))
    throw std::invalid_argument(fmt::format("nn::{}: output view {} for inputs {}", name,
                                            g.shape(y).str(), g.shape(a).str()));
  OpDef op;
  op.name = name;
  op.inputs = {a, b};
  op.outputs = {y};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    ops::axpby(rec, io.in(0), alpha, io.in(1), beta, io.out(0));
  };
  op.backward = [=](Recorder& rec, const NodeIO& io) {
    if (io.needs_grad(0)) ops::scale(rec, io.grad_out(0), alpha, io.grad_in(0), io.accumulate(0));
    if (io.needs_grad(1)) ops::scale(rec, io.grad_out(0), beta, io.grad_in(1), io.accumulate(1));
  };
  g.add(std::move(op));
  return y;
}

Value scale(Graph& g, Value a, float alpha) {
  Value y = g.tensor(g.shape(a), "scale");
  OpDef op;
  op.name = "scale";
  op.inputs = {a};
  op.outputs = {y};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    ops::scale(rec, io.in(0), alpha, io.out(0));
  };
  op.backward = [=](Recorder& rec, const NodeIO& io) {
    ops::scale(rec, io.grad_out(0), alpha, io.grad_in(0), io.accumulate(0));
  };
  g.add(std::move(op));
  return y;
}

Value multiply(Graph& g, Value a, Value b) {
  const Shape sa = g.shape(a), sb = g.shape(b);
  bool broadcast = sb.c == 1 && sa.c != 1;
  if (!(sa == sb) && !(broadcast && sb.n == sa.n && sb.h == sa.h && sb.w == sa.w))
    throw std::invalid_argument(
        fmt::format("nn::multiply: shapes {} and {} do not match", sa.str(), sb.str()));
  Value y = g.tensor(sa, "multiply");
  OpDef op;
  op.name = "multiply";
  op.inputs = {a, broadcast ? g.stop_gradient(b) : b};
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    ops::multiply(rec, io.in(0), io.in(1), io.out(0));
  };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    if (io.needs_grad(0))
      ops::multiply(rec, io.grad_out(0), io.in(1), io.grad_in(0), 1.0f, io.accumulate(0));
    if (io.needs_grad(1))
      ops::multiply(rec, io.grad_out(0), io.in(0), io.grad_in(1), 1.0f, io.accumulate(1));
  };
  g.add(std::move(op));
  return y;
}

void copy_into(Graph& g, Value a, Value dst) {
  if (!(g.shape(a) == g.shape(dst)))
    throw std::invalid_argument(fmt::format("nn::copy_into: shapes {} and {} differ",
                                            g.shape(a).str(), g.shape(dst).str()));
  OpDef op;
  op.name = "copy";
  op.inputs = {a};
  op.outputs = {dst};
  op.forward = [](Recorder& rec, const NodeIO& io) { ops::scale(rec, io.in(0), 1.0f, io.out(0)); };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    ops::scale(rec, io.grad_out(0), 1.0f, io.grad_in(0), io.accumulate(0));
  };
  g.add(std::move(op));
}

}  // namespace occ::nn

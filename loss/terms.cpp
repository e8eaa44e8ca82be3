// Graph ops of the loss terms (loss/photometric.h, census.h, smoothness.h, inpainting.h)
// over the fused kernels of loss/kernels.h.
#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "loss/census.h"
#include "loss/inpainting.h"
#include "loss/kernels.h"
#include "loss/photometric.h"
#include "loss/smoothness.h"

namespace occ::loss {
namespace {

void check(bool cond, const std::string& op, const std::string& what) {
  if (!cond) throw std::invalid_argument(fmt::format("loss::{}: {}", op, what));
}

void check_pair(Graph& g, const std::string& op, Value a, Value b, int half_batch) {
  const Shape sa = g.shape(a);
  check(sa == g.shape(b), op, fmt::format("shapes {} and {} differ", sa.str(), g.shape(b).str()));
  check(half_batch > 0 && sa.n == 2 * half_batch, op,
        fmt::format("batch {} is not 2 x half batch {}", sa.n, half_batch));
}

void check_mask(Graph& g, const std::string& op, Value m, const Shape& s) {
  if (!m.valid()) return;
  const Shape ms = g.shape(m);
  check(ms.n == s.n && ms.c == 1 && ms.h == s.h && ms.w == s.w, op,
        fmt::format("mask {} must be {}x1x{}x{}", ms.str(), s.n, s.h, s.w));
}

// Input slots of a weighted term: a, b, then the present masks (through stop_gradient).
struct WeightSlots {
  int a = -1, b = -1;
  bool complement = false;
  kernels::LossWeights of(const NodeIO& io) const {
    kernels::LossWeights w;
    if (a >= 0) w.a = io.in(size_t(a));
    if (b >= 0) w.b = io.in(size_t(b));
    w.complement_a = complement;
    return w;
  }
};

WeightSlots add_weights(Graph& g, OpDef& op, Value wa, Value wb, bool complement) {
  WeightSlots s;
  s.complement = complement;
  if (wa.valid()) {
    s.a = int(op.inputs.size());
    op.inputs.push_back(g.stop_gradient(wa));
  }
  if (wb.valid()) {
    s.b = int(op.inputs.size());
    op.inputs.push_back(g.stop_gradient(wb));
  }
  return s;
}

Tensor grad_or_none(const NodeIO& io, size_t i) {
  return io.needs_grad(i) ? io.grad_in(i) : Tensor();
}
bool accumulate_of(const NodeIO& io, size_t i) {
  return io.needs_grad(i) && io.accumulate(i);
}

Value psi_term(Graph& g, const std::string& name, Value a, Value b, Value wa, Value wb,
               int half_batch, bool complement, Value* norm_out) {
  check_pair(g, name, a, b, half_batch);
  const Shape s = g.shape(a);
  check_mask(g, name, wa, s);
  check_mask(g, name, wb, s);
  Value loss = g.tensor({1, 1, 1, 1}, name);
  Value norm = g.tensor({1, 1, 1, kernels::kNormFloats}, name + ".norm");
  OpDef op;
  op.name = name;
  op.inputs = {a, b};
  WeightSlots slots = add_weights(g, op, wa, wb, complement);
  op.outputs = {loss, norm};
  op.forward_scratch = {kernels::psi_loss_partials(s)};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    kernels::psi_loss_forward(rec, io.in(0), io.in(1), slots.of(io), half_batch, io.scratch(0),
                              io.out(0), io.out(1));
  };
  op.backward = [=](Recorder& rec, const NodeIO& io) {
    kernels::psi_loss_backward(rec, io.in(0), io.in(1), slots.of(io), half_batch, io.out(1),
                               io.grad_out(0), grad_or_none(io, 0), accumulate_of(io, 0),
                               grad_or_none(io, 1), accumulate_of(io, 1));
  };
  g.add(std::move(op));
  if (norm_out) *norm_out = norm;
  return loss;
}

}  // namespace

Value photometric(Graph& g, Value first, Value second_warped, Value weight_a, Value weight_b,
                  int half_batch, bool complement_a, Value* norm) {
  return psi_term(g, "photometric", first, second_warped, weight_a, weight_b, half_batch,
                  complement_a, norm);
}

Value masked_psi(Graph& g, Value a, Value b, Value weight, int half_batch, Value* norm) {
  return psi_term(g, "masked_psi", a, b, weight, Value{}, half_batch, false, norm);
}

Value census(Graph& g, Value first, Value second_warped, Value weight_a, Value weight_b,
             int half_batch, bool complement_a, Value* norm_out) {
  const std::string name = "census";
  check_pair(g, name, first, second_warped, half_batch);
  const Shape s = g.shape(first);
  check(s.c == 3, name, fmt::format("images {} must be RGB (3 channels)", s.str()));
  check_mask(g, name, weight_a, s);
  check_mask(g, name, weight_b, s);
  Value loss = g.tensor({1, 1, 1, 1}, name);
  Value norm = g.tensor({1, 1, 1, kernels::kNormFloats}, name + ".norm");
  Value saved = g.tensor(kernels::census_saved_shape(s), name + ".saved");
  OpDef op;
  op.name = name;
  op.inputs = {first, second_warped};
  WeightSlots slots = add_weights(g, op, weight_a, weight_b, complement_a);
  op.outputs = {loss, norm, saved};
  op.forward_scratch = {kernels::census_partials(s)};
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    kernels::census_forward(rec, io.in(0), io.in(1), slots.of(io), half_batch, io.scratch(0),
                            io.out(2), io.out(0), io.out(1));
  };
  op.backward = [=](Recorder& rec, const NodeIO& io) {
    kernels::census_backward(rec, io.in(0), io.in(1), io.out(2), half_batch, io.out(1),
                             io.grad_out(0), grad_or_none(io, 0), accumulate_of(io, 0),
                             grad_or_none(io, 1), accumulate_of(io, 1));
  };
  g.add(std::move(op));
  if (norm_out) *norm_out = norm;
  return loss;
}

Value smoothness(Graph& g, Value flow2n, int half_batch, Value image, float edge) {
  const Shape s = g.shape(flow2n);
  check(half_batch > 0 && s.n == 2 * half_batch, "smoothness",
        fmt::format("batch {} is not 2 x half batch {}", s.n, half_batch));
  check(std::isfinite(edge) && edge >= 0, "smoothness",
        fmt::format("edge weighting {} is not finite and >= 0", edge));
  const bool weighted = edge > 0;
  if (weighted)
    check(image.valid() && g.shape(image) == Shape{s.n, 3, s.h, s.w}, "smoothness",
          "edge weighting needs the images, 2N x 3 x H x W like the flow");
  Value loss = g.tensor({1, 1, 1, 1}, "smoothness");
  OpDef op;
  op.name = "smoothness";
  op.inputs = {flow2n};
  if (weighted) op.inputs.push_back(g.stop_gradient(image));
  op.outputs = {loss};
  op.forward_scratch = {kernels::smoothness_partials(s)};
  auto weights = [=](const NodeIO& io) {
    return weighted ? kernels::SmoothEdge{io.in(1), edge} : kernels::SmoothEdge{};
  };
  op.forward = [=](Recorder& rec, const NodeIO& io) {
    kernels::smoothness_forward(rec, io.in(0), half_batch, io.scratch(0), io.out(0), weights(io));
  };
  op.backward = [=](Recorder& rec, const NodeIO& io) {
    kernels::smoothness_backward(rec, io.in(0), half_batch, io.grad_out(0), io.grad_in(0),
                                 io.accumulate(0), weights(io));
  };
  g.add(std::move(op));
  return loss;
}

Value inpainting_source(Graph& g, Value image, Value mask) {
  const Shape s = g.shape(image);
  check_mask(g, "inpainting_source", mask, s);
  check(mask.valid(), "inpainting_source", "mask must be given");
  Value y = g.tensor(s, "inpainting_source");
  OpDef op;
  op.name = "inpainting_source";
  op.inputs = {image, g.stop_gradient(mask)};
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    kernels::mask_out(rec, io.in(0), io.in(1), io.out(0));
  };
  op.backward = [](Recorder& rec, const NodeIO& io) {
    kernels::mask_out(rec, io.grad_out(0), io.in(1), io.grad_in(0), io.accumulate(0));
  };
  g.add(std::move(op));
  return y;
}

}  // namespace occ::loss

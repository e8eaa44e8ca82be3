// nn::DenseInput: a dense block's input tensor with a packed mirror for its convs.
#include <fmt/format.h>

#include "engine/nn/nn.h"

namespace occ::nn {
namespace {

bool same_geometry(const ops::Conv2dParams& a, const ops::Conv2dParams& b) {
  return a.k == b.k && a.stride == b.stride && a.dilation == b.dilation;
}

}  // namespace

DenseInput::DenseInput(Graph& g, Value x, const ops::Conv2dParams& p) : g_(g), x_(x), p_(p) {
  if (auto ms =
          ops::conv2d_mirror_shape(g.context(), g.shape(x), p, ops::conv2d_tuning(g.context())))
    mirror_ = g.tensor(*ms, "dense.mirror");
}

Value DenseInput::conv2d(int c, Value w, Value b, const ops::Conv2dParams& p, Value y) {
  const Shape xs0 = g_.shape(x_);
  if (c < 1 || c > xs0.c)
    throw std::invalid_argument(
        fmt::format("nn::DenseInput: prefix of {} channels of {}", c, xs0.str()));
  const Value x = g_.slice_channels(x_, 0, c);
  if (!mirror_.valid() || !same_geometry(p, p_)) return detail::conv2d(g_, x, w, b, p, y, Value{});
  // Pack the channels no conv read yet: blocks from packed_ / 8 (that block is repacked
  // whole; its channels past packed_ were zero) to ceil(c / 8).
  if (c > packed_) {
    const int b0 = packed_ / 8, nb = (c + 7) / 8 - b0;
    OpDef pk;
    pk.name = "conv2d_pack_mirror";
    pk.inputs = {g_.stop_gradient(g_.slice_channels(x_, 8 * b0, c - 8 * b0))};
    pk.outputs = {g_.slice_channels(mirror_, b0, nb)};
    pk.forward = [p = p_, t = ops::conv2d_tuning(g_.context())](Recorder& rec, const NodeIO& io) {
      ops::conv2d_pack_mirror(rec, io.in(0), 0, io.in(0).c(), io.out(0), p, t);
    };
    g_.add(std::move(pk));
    packed_ = c;
  }
  return detail::conv2d(g_, x, w, b, p, y, g_.slice_channels(mirror_, 0, (c + 7) / 8));
}

}  // namespace occ::nn

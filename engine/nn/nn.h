#pragma once
// Graph-building functions: each adds one op (forward + backward recorders) to a Graph,
// so a network reads like its math: y = nn::conv2d(g, x, w, b, {3, 1, 1, true}).
#include <string>
#include <utility>

#include "engine/graph/graph.h"

namespace occ::nn {

// y = alpha * a + beta * b (b the same shape as a).
// Written into `y` when given (a view).
Value axpby(Graph& g, Value a, float alpha, Value b, float beta, const std::string& name = "axpby",
            Value y = {});
inline Value add(Graph& g, Value a, Value b, Value y = {}) {
  return axpby(g, a, 1.0f, b, 1.0f, "add", y);
}
inline Value sub(Graph& g, Value a, Value b) {
  return axpby(g, a, 1.0f, b, -1.0f, "sub");
}
Value scale(Graph& g, Value a, float alpha);
// y = a * b, b the same shape or 1 channel broadcast over a's channels (a mask; the
// broadcast operand takes no gradient).
Value multiply(Graph& g, Value a, Value b);
// Writes a into the view `dst` (e.g. a channel slice of a concat tensor).
void copy_into(Graph& g, Value a, Value dst);

}  // namespace occ::nn

#include "engine/ops/conv2d.h"

namespace occ::nn {

// y = conv(x, w, b) (+ LReLU), written into `y` when given (a view, e.g. a dense block's
// slice), else into a new tensor. w: OIHW parameter, b: [cout] parameter.
Value conv2d(Graph& g, Value x, Value w, Value b, const ops::Conv2dParams& p, Value y = {});
namespace detail {
// nn::conv2d reading x packed from `mirror` (a DenseInput's) when valid.
Value conv2d(Graph& g, Value x, Value w, Value b, const ops::Conv2dParams& p, Value y,
             Value mirror);
}  // namespace detail

// The input of a dense block: convs that read channel prefixes [0, c) of one tensor x.
// Where the kernels allow (ops::conv2d_mirror_shape), x gets a packed mirror: each channel
// is packed once, when a conv first reads it, and the convs (forward and weight gradient)
// of geometry `p` read the mirror instead of packing their whole prefix anew. Other convs
// (another dilation, say) fall back to nn::conv2d.
class DenseInput {
 public:
  DenseInput(Graph& g, Value x, const ops::Conv2dParams& p);
  // y = conv(x[:, 0:c], w, b) (+ LReLU), into `y` when given.
  Value conv2d(int c, Value w, Value b, const ops::Conv2dParams& p, Value y = {});

 private:
  Graph& g_;
  Value x_, mirror_;
  ops::Conv2dParams p_;
  int packed_ = 0;  // channels [0, packed_) are in the mirror
};

// Cost volume of fa against fb (radius r, optional fused LReLU), into y when given.
Value correlation(Graph& g, Value fa, Value fb, int radius, bool lrelu, Value y = {});
// SPEC §2.2 step 3's normalisation: a and b minus the per-sample mean over both, divided by
// sqrt(variance + 1e-6) (engine/ops/moments_norm.h); gradients flow through mu and var.
// Returns {a^, b^}.
std::pair<Value, Value> moments_norm(Graph& g, Value a, Value b);
// Bilinear resize to out_h x out_w (factor = out / in), flow mode scales the values.
Value resize(Graph& g, Value x, int out_h, int out_w, bool flow);
// up2 / up4 with the SPEC's geometry, output cropped to out_h x out_w (SPEC §2.4).
Value upsample(Graph& g, Value x, int factor, int out_h, int out_w, bool flow);
Value avgpool2x2(Graph& g, Value x);
// A tensor of zeros with no gradient path (e.g. the level-0 previous flow).
// Into `y` when given (a view; s is then ignored).
Value zeros(Graph& g, Shape s, Value y = {});
// Backward warp W(x, flow)(p) = S(x, p + flow(p)) (SPEC §1), gradients to x and flow.
Value warp(Graph& g, Value x, Value flow);

}  // namespace occ::nn

namespace occ::nn {

// 1-element sum / mean of all elements.
Value sum(Graph& g, Value x);
Value mean(Graph& g, Value x);

}  // namespace occ::nn

#pragma once
// conv2d (SPEC §1): k x k convolution (odd k), stride 1 or 2, dilation >= 1, padding
// d*(k-1)/2 (output ceil(H/s) x ceil(W/s)), bias, optional fused LReLU (slope 0.1).
// Weights OIHW (cout x cin x k x k, contiguous), bias length cout (any contiguous tensor
// of cout elements). x, y, dy, dx may be channel-slice views (a dense block's concat).
// A stride-1 conv with dilation >= both input sides runs as a 1x1 conv of the centre taps
// (every other tap reads only padding; their weight gradient is exactly 0).
// Every function takes the tuning (engine/ops/conv2d/tuning.h; the context's choice is
// conv2d_tuning(ctx)); scratch sizes depend on it, so size and record with the same one.
// The parts: conv2d/conv2d.cpp (variants, forward, grad-input), conv2d/plan.cpp (tiles,
// packing geometry, slicing), conv2d/packed.cpp (packing, the packed conv),
// conv2d/grad_weight.cpp, conv2d/naive.cpp (the plain kernels).
#include <cstddef>
#include <optional>

#include "engine/ops/conv2d/tuning.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

struct Conv2dParams {
  int k = 3, stride = 1, dilation = 1;
  bool lrelu = false;  // y = LReLU(conv + b) when set
  int pad() const { return dilation * (k - 1) / 2; }
  int out_size(int in) const { return (in - 1) / stride + 1; }
};

// ---- A packed input kept across ops (a dense block's mirror)
// The convs of a dense block read channel prefixes [0, c) of one tensor, and their weight
// gradients read them again: packing each conv's input anew costs ~2x the block's channels
// a conv. A mirror holds the tensor in the kernels' packed layout (channel blocks of 8 as
// its channels: n x ceil(c/8) x hp x 8 wp), packed block by block as channels are written;
// every conv with the same geometry (k, stride, dilation, size) reads it.
//
// The mirror's shape for conv inputs of shape x (x.c: all the channels it will hold), or
// nullopt where the convs cannot read a mirror (plain kernels, a conv reduced to 1x1, a
// mirror past one texel binding).
std::optional<Shape> conv2d_mirror_shape(Context& ctx, Shape x, const Conv2dParams& p,
                                         const Conv2dTuning& t);

// Packs channels [c0, c1) of x (rounded out to whole blocks of 8; channels past c1 in the
// last block are 0) into `mirror` (conv2d_mirror_shape(x) or a batch slice of it).
void conv2d_pack_mirror(Recorder& rec, const Tensor& x, int c0, int c1, const Tensor& mirror,
                        const Conv2dParams& p, const Conv2dTuning& t);

// Scratch floats conv2d_forward needs (packed weights, and the packed input unless it
// reads a mirror).
size_t conv2d_forward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                     const Conv2dTuning& t, bool mirror = false);

// y = [LReLU](conv(x, w) + b). y: n x cout x ceil(h/s) x ceil(w/s). `mirror`, when
// defined: x packed (channel blocks [0, ceil(cin/8)) of a conv2d_mirror_shape view).
void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p, const Conv2dTuning& t,
                    const Tensor& scratch, const Tensor& mirror = {});

// Scratch floats conv2d_grad_input needs (packed weights and packed dy).
size_t conv2d_grad_input_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                        const Conv2dTuning& t);

// dx (+)= conv^T(dy * LReLU'(y), w). y is the forward output (only read when p.lrelu;
// LReLU'(y) = y > 0 ? 1 : 0.1, SPEC §1). dx has x's shape.
void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, const Conv2dTuning& t,
                       bool accumulate, const Tensor& scratch);

// Scratch floats conv2d_grad_weight needs for a forward input of shape x_shape and cout
// output channels (per-chunk partial sums of the N*Ho*Wo reduction).
size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                         const Conv2dTuning& t, bool mirror = false);

// dw (+)= sum_{n,oy,ox} g * x (patch), db (+)= sum g, g = dy * LReLU'(y) when p.lrelu.
// Two passes (per-chunk partial sums into `scratch`, then a fixed-order sum): deterministic,
// no atomics. scratch: any tensor of >= conv2d_grad_weight_scratch_floats(...) elements,
// used only while this work runs (it may be shared with other ops' scratch). `mirror`,
// when defined: x packed, as for conv2d_forward (then x is not packed again).
void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p,
                        const Conv2dTuning& t, bool accumulate, const Tensor& scratch,
                        const Tensor& mirror = {});

// Scratch floats conv2d_backward needs (mirror: as for conv2d_grad_weight).
size_t conv2d_backward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                      const Conv2dTuning& t, bool mirror = false);

// conv2d_grad_input (when dx is defined) and conv2d_grad_weight (when dw is defined)
// together: where both read g = dy * LReLU'(y) packed alike (stride 1, one piece), g is
// packed once for both.
void conv2d_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                     const Tensor& w, const Tensor& dx, const Tensor& dw, const Tensor& db,
                     const Conv2dParams& p, const Conv2dTuning& t, bool accumulate_dx,
                     bool accumulate_w, const Tensor& scratch, const Tensor& mirror = {});

}  // namespace occ::ops

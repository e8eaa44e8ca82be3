#pragma once
// conv2d (SPEC §1): k x k convolution (odd k), stride 1 or 2, dilation >= 1, padding
// d*(k-1)/2 (output ceil(H/s) x ceil(W/s)), bias, optional fused LReLU (slope 0.1).
// Weights OIHW (cout x cin x k x k, contiguous), bias length cout (any contiguous tensor
// of cout elements). x, y, dy, dx may be channel-slice views (a dense block's concat).
// A stride-1 conv with dilation >= both input sides runs as a 1x1 conv of the centre taps
// (every other tap reads only padding; their weight gradient is exactly 0).
#include <cstddef>

#include "engine/recorder.h"
#include "engine/tensor.h"

namespace occ::ops {

struct Conv2dParams {
  int k = 3, stride = 1, dilation = 1;
  bool lrelu = false;  // y = LReLU(conv + b) when set
  int pad() const { return dilation * (k - 1) / 2; }
  int out_size(int in) const { return (in - 1) / stride + 1; }
};

// Scratch floats conv2d_forward needs (a packed copy of the weights).
size_t conv2d_forward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p);

// y = [LReLU](conv(x, w) + b). y: n x cout x ceil(h/s) x ceil(w/s).
void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p, const Tensor& scratch);

// Scratch floats conv2d_grad_input needs (packed weights and packed dy).
size_t conv2d_grad_input_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p);

// dx (+)= conv^T(dy * LReLU'(y), w). y is the forward output (only read when p.lrelu;
// LReLU'(y) = y > 0 ? 1 : 0.1, SPEC §1). dx has x's shape.
void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, bool accumulate,
                       const Tensor& scratch);

// Scratch floats conv2d_grad_weight needs for a forward input of shape x_shape and cout
// output channels (per-chunk partial sums of the N*Ho*Wo reduction).
size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p);

// dw (+)= sum_{n,oy,ox} g * x (patch), db (+)= sum g, g = dy * LReLU'(y) when p.lrelu.
// Two passes (per-chunk partial sums into `scratch`, then a fixed-order sum): deterministic,
// no atomics. scratch: any tensor of >= conv2d_grad_weight_scratch_floats(...) elements,
// used only while this work runs (it may be shared with other ops' scratch).
void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                        const Tensor& scratch);

// The packed operands of one dispatch stay under this many bytes (default 64 MiB, so
// every binding fits maxStorageBufferRange): bigger batches run in slices of samples.
// Returns the previous value. A testing hook (the conformance suite forces slicing);
// scratch sizes depend on it, so query them after setting it.
uint64_t conv2d_set_max_packed_bytes(uint64_t bytes);

}  // namespace occ::ops

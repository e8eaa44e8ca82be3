#pragma once
// conv2d (SPEC §1): k x k convolution (odd k), stride 1 or 2, dilation >= 1, padding
// d*(k-1)/2 (output ceil(H/s) x ceil(W/s)), bias, optional fused LReLU (slope 0.1).
// Weights OIHW (cout x cin x k x k, contiguous), bias length cout (any contiguous tensor
// of cout elements). x, y, dy, dx may be channel-slice views (a dense block's concat).
// A stride-1 conv with dilation >= both input sides runs as a 1x1 conv of the centre taps
// (every other tap reads only padding; their weight gradient is exactly 0).
#include <cstddef>
#include <optional>

#include "engine/recorder.h"
#include "engine/tensor.h"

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
std::optional<Shape> conv2d_mirror_shape(Context& ctx, Shape x, const Conv2dParams& p);

// Packs channels [c0, c1) of x (rounded out to whole blocks of 8; channels past c1 in the
// last block are 0) into `mirror` (conv2d_mirror_shape(x) or a batch slice of it).
void conv2d_pack_mirror(Recorder& rec, const Tensor& x, int c0, int c1, const Tensor& mirror,
                        const Conv2dParams& p);

// Scratch floats conv2d_forward needs (packed weights, and the packed input unless it
// reads a mirror).
size_t conv2d_forward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                     bool mirror = false);

// y = [LReLU](conv(x, w) + b). y: n x cout x ceil(h/s) x ceil(w/s). `mirror`, when
// defined: x packed (channel blocks [0, ceil(cin/8)) of a conv2d_mirror_shape view).
void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p, const Tensor& scratch,
                    const Tensor& mirror = {});

// Scratch floats conv2d_grad_input needs (packed weights and packed dy).
size_t conv2d_grad_input_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p);

// dx (+)= conv^T(dy * LReLU'(y), w). y is the forward output (only read when p.lrelu;
// LReLU'(y) = y > 0 ? 1 : 0.1, SPEC §1). dx has x's shape.
void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, bool accumulate,
                       const Tensor& scratch);

// Scratch floats conv2d_grad_weight needs for a forward input of shape x_shape and cout
// output channels (per-chunk partial sums of the N*Ho*Wo reduction).
size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                         bool mirror = false);

// dw (+)= sum_{n,oy,ox} g * x (patch), db (+)= sum g, g = dy * LReLU'(y) when p.lrelu.
// Two passes (per-chunk partial sums into `scratch`, then a fixed-order sum): deterministic,
// no atomics. scratch: any tensor of >= conv2d_grad_weight_scratch_floats(...) elements,
// used only while this work runs (it may be shared with other ops' scratch). `mirror`,
// when defined: x packed, as for conv2d_forward (then x is not packed again).
void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                        const Tensor& scratch, const Tensor& mirror = {});

// Scratch floats conv2d_backward needs (mirror: as for conv2d_grad_weight).
size_t conv2d_backward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                      bool mirror = false);

// conv2d_grad_input (when dx is defined) and conv2d_grad_weight (when dw is defined)
// together: where both read g = dy * LReLU'(y) packed alike (stride 1, one piece), g is
// packed once for both.
void conv2d_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                     const Tensor& w, const Tensor& dx, const Tensor& dw, const Tensor& db,
                     const Conv2dParams& p, bool accumulate_dx, bool accumulate_w,
                     const Tensor& scratch, const Tensor& mirror = {});

// The packed operands of one dispatch stay under this many bytes (default 64 MiB, so
// every binding fits maxStorageBufferRange): bigger batches run in slices of samples.
// Returns the previous value. A testing hook (the conformance suite forces slicing);
// scratch sizes depend on it, so query them after setting it.
uint64_t conv2d_set_max_packed_bytes(uint64_t bytes);

// Workgroups the conv kernel's grid puts in one row before it adds rows (default 65,535,
// maxComputeWorkGroupCount[0]'s guaranteed minimum). Returns the previous value. A testing
// hook: the conformance suite forces the 2-D grid on small shapes.
uint32_t conv2d_set_max_grid_x(uint32_t groups);

// Output slots a grad-weight lane takes a loop iteration (1-4, default 2; 1 also keeps the
// row-by-row loop where rows fill the lanes). Returns the previous value. A testing hook:
// the conformance suite runs 1 and 3 on some cases.
int conv2d_set_grad_weight_pieces(int q);

// Whether the input packing reads 4 pixels a texel fetch where the source's width and
// offsets are multiples of 4 (default on; OCCFLOW_CONV_PACK_VEC4=0 turns it off). Returns
// the previous value. A testing hook: the conformance suite runs cases both ways.
bool conv2d_set_pack_vec4(bool on);

// Whether the input packing takes small planes (under 256 invocations each) in one flat
// range of invocations rather than whole workgroups a plane (default on;
// OCCFLOW_CONV_PACK_FLAT=0 turns it off). Returns the previous value. A testing hook.
bool conv2d_set_pack_flat(bool on);

// Whether the conv kernel stores a lane's 4 consecutive outputs of a row as one vec4 where
// they are 4-aligned in the output (default on; OCCFLOW_CONV_VEC4_STORE=0 turns it off).
// Returns the previous value. A testing hook.
bool conv2d_set_conv_vec4_store(bool on);

// Whether grad-weight's workgroups of a 3x3 stride-1 conv take all 3 kernel rows (each
// fetched dy pixel serves 3x the products; default on; OCCFLOW_CONV_GW_ALL_ROWS=0: one row
// a workgroup). Returns the previous value. A testing hook: the conformance suite runs
// cases both ways.
bool conv2d_set_grad_weight_all_rows(bool on);

}  // namespace occ::ops

#pragma once
// Bilinear backward warp W(X, V)(p) = S(X, p + V(p)) (SPEC §1) and the windowed warp that
// samples a larger source at a per-sample origin (under loss/bdw.h's boundary dilated
// warp, SPEC §4), forward and backward. Shaders: warp_forward.comp, warp_backward.comp,
// warp_grad_absmax.comp, warp_grad_resolve.comp.
//
// Conventions: positions in pixel coordinates, zero padding, x0 = floor(q) and fraction
// q - x0 (at an integer position the derivative by q is the forward difference). Every
// tensor may be a channel-slice view.
//
// Determinism of the gradient by X (a scatter): contributions are accumulated exactly in
// 64-bit fixed point with 32-bit integer atomics (order-independent, so bit-identical every
// run, no float atomics), scaled per (n, c) plane from the plane's max |dY| so the sum
// cannot overflow; the result is then rounded once to float. The fixed-point resolution is
// about max|dY| * H*W * 2^-62 per contribution, far finer than float32 rounding.
#include <cstdint>

#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// y = W(x, flow). x: N x C x H x W, flow: N x 2 x H x W (u, v), y: N x C x H x W.
void warp_forward(Recorder& rec, const Tensor& x, const Tensor& flow, const Tensor& y);

// Elements (floats) of the scratch tensor warp_backward needs for a gradient by x of x's
// shape: N*C plane maxima plus a 64-bit accumulator per element of x.
int64_t warp_backward_scratch_elems(const Shape& x);

// Gradients of the warp. dy: N x C x H x W. dx (N x C x H x W) and dflow (N x 2 x H x W) may
// each be undefined to skip it; accumulate_* adds into that gradient instead of
// overwriting. When dx is defined, `scratch` must be a contiguous tensor of at least
// warp_backward_scratch_elems(x.shape()) elements; it is overwritten (zeroed here) and may
// be reused by later ops once this work has run (the recorder orders the accesses).
void warp_backward(Recorder& rec, const Tensor& dy, const Tensor& x, const Tensor& flow,
                   const Tensor& dx, const Tensor& dflow, bool accumulate_dx, bool accumulate_dflow,
                   const Tensor& scratch = Tensor());

// Windowed warp: y(n, c, p) = S(xraw_n, p0_n + p + flow_n(p)). xraw: N x C x Hr x Wr
// (a window larger than the output), flow: N x 2 x H x W, p0: the crop offsets (x, y) per sample as
// 2N contiguous floats (shape N x 2 x 1 x 1), y: N x C x H x W. mask (N x 1 x H x W, may be
// undefined) gets 1 where the sample position lies inside [0, Wr-1] x [0, Hr-1] (closed),
// else 0. With p0 = 0 and xraw the crop it equals warp_forward.
void warp_window_forward(Recorder& rec, const Tensor& xraw, const Tensor& flow, const Tensor& p0,
                         const Tensor& y, const Tensor& mask);

// Gradient of the windowed warp by the flow only (the window is data).
void warp_window_backward(Recorder& rec, const Tensor& dy, const Tensor& xraw, const Tensor& flow,
                          const Tensor& p0, const Tensor& dflow, bool accumulate);

}  // namespace occ::ops

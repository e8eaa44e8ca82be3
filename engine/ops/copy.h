#pragma once
// Copies between views, replicate padding and cropping, with their backward. Shaders:
// shaders/engine/copy_window.comp and shaders/engine/copy_window_backward.comp implement one
// general op, a "window": y[n,c,i,j] (+)= x[n,c, clamp(i + y0, 0, H-1), clamp(j + x0, 0, W-1)], and
// its transpose (a deterministic gather). copy, pad_replicate and crop are windows.
// Every tensor may be a channel-slice view (a concat's part); src and dst must not overlap.
// Empty tensors are a no-op. (ops::fill in elementwise.h fills views.)
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// dst (+)= src, same shape (a channel-slice copy for concat forward or backward). The
// backward of copy is copy(dy, dx, accumulate).
void copy(Recorder& rec, const Tensor& src, const Tensor& dst, bool accumulate = false);

// y = x padded on the right and bottom to y's (larger or equal) size by replicating the
// last column and row (SPEC §1: inputs padded to a multiple of 64, replicate border).
void pad_replicate(Recorder& rec, const Tensor& x, const Tensor& y);
// dx (+)= the gradient: dy on the interior, and each edge pixel of x also collects the
// gradients of all its replicas (the bottom-right pixel the whole padded corner).
void pad_replicate_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate);

// y = the y.h x y.w window of x at row y0, column x0 (default the top-left: cropping a
// padded output back to the original size). The window must lie inside x.
void crop(Recorder& rec, const Tensor& x, const Tensor& y, int y0 = 0, int x0 = 0);
// dx (+)= dy inside the window, 0 outside it (left unchanged outside when accumulating).
void crop_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate, int y0 = 0,
                   int x0 = 0);

// The general window (any offsets, negative included; the border replicated outside x).
void window(Recorder& rec, const Tensor& x, const Tensor& y, int y0, int x0,
            bool accumulate = false);
void window_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, int y0, int x0,
                     bool accumulate);

}  // namespace occ::ops

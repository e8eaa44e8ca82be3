#pragma once
// Double-precision references of engine/ops/resize.h (bilinear resize, half-pixel centres,
// PyTorch's align_corners=False rule).
#include "reference/ref_tensor.h"

namespace occ::ref {

// y = resize(x) to `out` (same n, c), with factors fy, fx (output pixels per input pixel):
// source position max(0, (o + 0.5) / f - 0.5), taps floor and floor + 1 clamped to the edge.
// Flow mode scales channel 0 by fx and channel 1 by fy.
RefTensor resize(const RefTensor& x, Shape out, double fy, double fx, bool flow);
// The gradient by x of sum(resize(x) * dy), written as a scatter of each output's taps.
RefTensor resize_backward(const RefTensor& dy, Shape in, double fy, double fx, bool flow);

}  // namespace occ::ref

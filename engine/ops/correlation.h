#pragma once
// Cost volume (SPEC §2.2 step 3; shaders: correlation_forward.comp, correlation_backward.comp).
// Inputs and outputs may be channel-slice views (the network writes the cost volume straight
// into the first (2r+1)^2 channels of the estimator's concat tensor).
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// y(n, j, p) = (1/C) sum_c fa(n, c, p) * fb(n, c, p + (dx, dy)), zero where p + (dx, dy) is
// outside the map, j = (dy + r)(2r + 1) + (dx + r); LReLU applied when `lrelu`.
// fa, fb: N x C x H x W; y: N x (2r+1)^2 x H x W.
void correlation_forward(Recorder& rec, const Tensor& fa, const Tensor& fb, const Tensor& y,
                         int radius, bool lrelu);

// Gradients of the loss by fa and fb from dy (the gradient by y). With `lrelu`, y is the
// forward output and the derivative LReLU'(y) = y > 0 ? 1 : 0.1 is applied; without it y
// may be undefined. dfa or dfb may be undefined to skip that gradient. `accumulate` adds
// into dfa / dfb instead of overwriting. One dispatch per gradient.
void correlation_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& fa,
                          const Tensor& fb, const Tensor& dfa, const Tensor& dfb, int radius,
                          bool lrelu, bool accumulate);

}  // namespace occ::ops

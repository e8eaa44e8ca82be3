#pragma once
// Double-precision reference of engine/ops/copy.h's window (copy, crop, replicate padding)
// and its backward.
#include "reference/ref_tensor.h"

namespace occ::ref {

// y[n,c,i,j] = x[n,c, clamp(i + y0, 0, H-1), clamp(j + x0, 0, W-1)], y of shape `out`.
RefTensor window(const RefTensor& x, Shape out, int y0, int x0);
// The gradient by x of sum(window(x) * dy), as a scatter.
RefTensor window_backward(const RefTensor& dy, Shape in, int y0, int x0);

}  // namespace occ::ref

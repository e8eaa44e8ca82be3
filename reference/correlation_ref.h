#pragma once
// Double-precision reference of the cost volume (SPEC §2.2 step 3) and its backward.
#include "reference/ref_tensor.h"

namespace occ::ref {

// Phi(n, j, p) = (1/C) sum_c fa(n, c, p) * fb(n, c, p + (dx, dy)), zero where p + (dx, dy)
// is outside the map, j = (dy + r)(2r + 1) + (dx + r); then LReLU when `lrelu`.
RefTensor correlation_forward(const RefTensor& fa, const RefTensor& fb, int radius, bool lrelu);

// Gradients of sum(y * dy) by fa and fb (either pointer may be null). With `lrelu` the
// derivative is taken from the output y: y > 0 ? 1 : 0.1 (SPEC §1).
void correlation_backward(const RefTensor& dy, const RefTensor& y, const RefTensor& fa,
                          const RefTensor& fb, int radius, bool lrelu, RefTensor* dfa,
                          RefTensor* dfb);

}  // namespace occ::ref

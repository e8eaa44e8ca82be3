#pragma once
// Double-precision reference of the joint moments normalisation (SPEC §2.2 step 3,
// engine/ops/moments_norm.h) and its backward through mu and var.
#include "reference/ref_tensor.h"

namespace occ::ref {

struct MomentsNormOut {
  RefTensor ya, yb;
  std::vector<double> mu, rstd;  // a sample each
};

// Per sample n: mu, var over all values of a and b together (population variance),
// ya = (a - mu) / sqrt(var + eps), yb likewise.
MomentsNormOut moments_norm_forward(const RefTensor& a, const RefTensor& b, double eps = 1e-6);

// Gradients of sum(ya * ga + yb * gb) by a and b, computed from the definition's chain rule
// (dy/dx directly plus the paths through mu and var), not from the simplified formula the
// shader uses.
void moments_norm_backward(const RefTensor& a, const RefTensor& b, const RefTensor& ga,
                           const RefTensor& gb, RefTensor* da, RefTensor* db, double eps = 1e-6);

}  // namespace occ::ref

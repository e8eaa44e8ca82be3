#pragma once
// Double-precision reference of bilinear sampling, the backward warp W(X, V) (SPEC §1) and
// the boundary dilated warp (SPEC §4), forward and backward.
#include <vector>

#include "reference/ref_tensor.h"

namespace occ::ref {

// S(X_{n,c}, (qx, qy)): bilinear with zero padding; x0 = floor(qx), fraction qx - x0.
double bilinear_sample(const RefTensor& x, int n, int c, double qx, double qy);

// y(n, c, p) = S(X_n,c, p0_n + p + V_n(p)). x: N x C x Hx x Wx; flow: N x 2 x H x W; the
// output is N x C x H x W. p0 holds (x, y) per sample (2N values) or is empty (zero
// offsets: the plain warp, with Hx = H, Wx = W). When mask is given it receives N x 1 x H x W
// with 1 where the sample position lies inside [0, Wx-1] x [0, Hx-1] (closed), else 0.
RefTensor warp_forward(const RefTensor& x, const RefTensor& flow,
                       const std::vector<double>& p0 = {}, RefTensor* mask = nullptr);

// Gradients of sum(y * dy) by x and by flow (either pointer may be null). The derivative by
// the position uses the forward difference at integer positions (x0 = floor(q), SPEC §1).
void warp_backward(const RefTensor& dy, const RefTensor& x, const RefTensor& flow, RefTensor* dx,
                   RefTensor* dflow, const std::vector<double>& p0 = {});

}  // namespace occ::ref

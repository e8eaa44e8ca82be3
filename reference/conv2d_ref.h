#pragma once
// Double-precision reference of conv2d (SPEC §1): k x k (odd k), stride s, dilation d,
// padding d*(k-1)/2 (output ceil(H/s) x ceil(W/s)), bias, optional fused LReLU (0.1).
// Weights OIHW (cout x cin x k x k), bias length cout. Written plainly, loops only.
#include "reference/ref_tensor.h"

namespace occ::ref {

struct ConvSpec {
  int k = 3, stride = 1, dilation = 1;
  bool lrelu = false;
  int pad() const { return dilation * (k - 1) / 2; }
  int out_size(int in) const { return (in - 1) / stride + 1; }
};

// w: cout x cin x k x k as a RefTensor of shape {cout, cin, k, k}; b: {1, cout, 1, 1}.
RefTensor conv2d_forward(const RefTensor& x, const RefTensor& w, const RefTensor& b,
                         const ConvSpec& p);
// dy * LReLU'(y) when lrelu (LReLU'(0) = 0.1: y > 0 ? 1 : 0.1), else dy.
RefTensor conv2d_pre_activation_grad(const RefTensor& dy, const RefTensor& y, const ConvSpec& p);
// Gradient by x (shape x_shape) given the output gradient dy and the forward output y.
RefTensor conv2d_grad_input(const RefTensor& dy, const RefTensor& y, const RefTensor& w,
                            Shape x_shape, const ConvSpec& p);
// Gradients by w ({cout, cin, k, k}) and b ({1, cout, 1, 1}).
void conv2d_grad_weight(const RefTensor& dy, const RefTensor& y, const RefTensor& x,
                        const ConvSpec& p, RefTensor& dw, RefTensor& db);

}  // namespace occ::ref

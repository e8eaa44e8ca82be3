#pragma once
// 2x2 average pooling, stride 2 (SPEC §1's image pyramid: I^(s) is this applied s times).
// Shaders: shaders/engine/avgpool_forward.comp, shaders/engine/avgpool_backward.comp.
//
// The output is floor(h / 2) x floor(w / 2), like torch's avg_pool2d(2) (ceil_mode off):
// an odd last row or column is dropped by the forward and gets gradient 0. Pyramid inputs
// are multiples of 64, so the levels there are exact halves. x and y may be channel-slice
// views; the input must be at least 2 x 2.
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// The output shape of avgpool2x2 for an input of shape s.
inline Shape avgpool2x2_shape(Shape s) {
  return {s.n, s.c, s.h / 2, s.w / 2};
}
// y = avgpool2x2(x); y must have avgpool2x2_shape(x.shape()).
void avgpool2x2(Recorder& rec, const Tensor& x, const Tensor& y);
// dx (+)= the gradient of avgpool2x2 given dy: 0.25 * dy of the window each pixel is in.
void avgpool2x2_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate);

}  // namespace occ::ops

#pragma once
// Bilinear resize with half-pixel centres (SPEC §1), exactly
// torch.nn.functional.interpolate(mode='bilinear', align_corners=False) (no antialias:
// downsampling is the same 2-tap formula, no area filter). Shaders:
// shaders/engine/resize_forward.comp, shaders/engine/resize_backward.comp.
//
// Geometry, per axis, for output index o of an input of `in` pixels:
//   s  = max(0, (o + 0.5) / factor - 0.5)        (factor = output pixels per input pixel)
//   i0 = min(floor(s), in - 1), i1 = min(i0 + 1, in - 1), weight of i1 = s - floor(s).
// The factor is y.h / x.h (y.w / x.w) unless given (ResizeScale), as F.interpolate's
// `size=` versus `scale_factor=`. Giving the factor decouples the geometry from the output
// size: y may then be any size, e.g. only the top-left h x w of up2 of a
// ceil(h/2) x ceil(w/2) map (SPEC §2.4); outputs past the input's end replicate its edge.
//
// Flow mode (2 channels, u then v): the values are scaled too, u by the x factor and v by
// the y factor (up2 multiplies flow values by 2, SPEC §1).
//
// x and y (dy and dx) may be channel-slice views; y must not overlap x.
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// Output pixels per input pixel along y and x; 0 means "from the sizes" (out / in).
struct ResizeScale {
  double y = 0, x = 0;
};

// y = resize(x) (x, y: same n and c).
void resize(Recorder& rec, const Tensor& x, const Tensor& y, bool flow = false,
            ResizeScale scale = {});
// dx (+)= the gradient of resize(x) -> y given dy: the transpose of the forward blend.
// Deterministic gather (each dx element sums its footprint in a fixed order).
void resize_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, bool accumulate,
                     bool flow = false, ResizeScale scale = {});

// Integer upsampling by `factor` (up2, up4 of SPEC §1): resize with ResizeScale{factor,
// factor}; y is usually factor * the input size, or a top-left crop of it.
inline void upsample(Recorder& rec, const Tensor& x, const Tensor& y, int factor,
                     bool flow = false) {
  resize(rec, x, y, flow, {double(factor), double(factor)});
}
inline void upsample_backward(Recorder& rec, const Tensor& dy, const Tensor& dx, int factor,
                              bool accumulate, bool flow = false) {
  resize_backward(rec, dy, dx, accumulate, flow, {double(factor), double(factor)});
}

}  // namespace occ::ops

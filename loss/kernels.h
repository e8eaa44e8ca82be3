#pragma once
// Fused kernels of the unsupervised loss terms (SPEC §5; docs/LOSSES.md), under the graph
// ops of loss/terms.cpp. Shaders: shaders/loss/.
//
// Batch convention: both flow directions are one batch of 2N samples, the first N the
// forward direction (V_f, I1, W(I2, V_f)), the last N the backward one. Every normalised
// term is computed per direction over its N samples and the two are added:
//   L = sum_{n < N} w e / (sum_{n < N} w + 1e-6) + sum_{n >= N} w e / (sum_{n >= N} w + 1e-6).
// Each forward is two dispatches: the fused error kernel writes per-workgroup partial sums
// (numerator, denominator) per direction, and loss_finalize adds them in a fixed order and
// writes the [1] loss plus `norm`: the two saved normalisers (sum w + 1e-6, forward then
// backward direction; the backward reads them) and the two numerators (sum w e), which a
// data-parallel run adds across ranks before the backward (train/batch_sums.h).
// Deterministic (no atomics) and every invocation stays far under lavapipe's loop limit.
// Every tensor argument may be a channel/batch view. `loss` is 1 element, `norm` 4.
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/tensor.h"

namespace occ {
// shaders/loss: the kernels below.
const ShaderSet& loss_shaders();
}  // namespace occ

namespace occ::loss::kernels {

// The floats of a normalised term's `norm`: normaliser f, normaliser b, numerator f, b.
constexpr int kNormFloats = 4;

// Per-pixel weight of a normalised term: w = (complement_a ? 1 - a : a) * b; an undefined
// mask counts as 1. Masks are 2N x 1 x H x W. No gradient flows into them.
struct LossWeights {
  Tensor a, b;
  bool complement_a = false;
};

// ---- masked psi-mean (photometric L_p, inpainting level term of L_a)
// e(p) = mean_c psi(a - b), psi(x) = (|x| + 0.01)^0.4. a, b: 2N x C x H x W.
Shape psi_loss_partials(Shape image);
void psi_loss_forward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                      int half_batch, const Tensor& partials, const Tensor& loss,
                      const Tensor& norm);
// grad_a / grad_b may be undefined (not needed); each has its own accumulate flag.
void psi_loss_backward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                       int half_batch, const Tensor& norm, const Tensor& grad_loss,
                       const Tensor& grad_a, bool accumulate_a, const Tensor& grad_b,
                       bool accumulate_b);

// ---- census (L_c): 7x7 census on grey 0..255, soft Hamming, psi, 3-pixel border
// a, b: 2N x 3 x H x W (RGB). `saved` (2N x 1 x H x W, census_saved_shape) is written by the
// forward and read by the backward: the per-pixel coefficient w psi'(dist).
Shape census_partials(Shape image);
Shape census_saved_shape(Shape image);
void census_forward(Recorder& rec, const Tensor& a, const Tensor& b, const LossWeights& w,
                    int half_batch, const Tensor& partials, const Tensor& saved, const Tensor& loss,
                    const Tensor& norm);
void census_backward(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& saved,
                     int half_batch, const Tensor& norm, const Tensor& grad_loss,
                     const Tensor& grad_a, bool accumulate_a, const Tensor& grad_b,
                     bool accumulate_b);

// ---- smoothness (L_s): mean |dx V| + mean |dy V| per direction, forward differences.
// The means divide by the number of difference elements of one direction:
// N*2*H*(W-1) for dx and N*2*(H-1)*W for dy (a term with no element, W = 1 or H = 1, is 0).
// Not SPEC: `edge` > 0 weights each difference by exp(-edge * mean_c |dI|), the same
// difference of `image` (2N x 3 x H x W, the frame each flow starts in; no gradient);
// edge 0 (SPEC's L_s) needs no image.
struct SmoothEdge {
  Tensor image;
  float edge = 0.0f;
};
Shape smoothness_partials(Shape flow);
void smoothness_forward(Recorder& rec, const Tensor& flow, int half_batch, const Tensor& partials,
                        const Tensor& loss, const SmoothEdge& weights = {});
void smoothness_backward(Recorder& rec, const Tensor& flow, int half_batch, const Tensor& grad_loss,
                         const Tensor& grad_flow, bool accumulate, const SmoothEdge& weights = {});

// ---- y (+)= x * (1 - mask): the inpainting source Q = I (1 - M); mask 1 channel.
void mask_out(Recorder& rec, const Tensor& x, const Tensor& mask, const Tensor& y,
              bool accumulate = false);

}  // namespace occ::loss::kernels

#pragma once
// Joint moments normalisation of two maps (SPEC §2.2 step 3, `corr_normalize: moments`):
// for each sample n, mu and var are the mean and population variance of all 2 * C * H * W
// values of a and b together, and
//   ya = (a - mu) * rstd,  yb = (b - mu) * rstd,  rstd = 1 / sqrt(var + eps).
// Shaders: moments_norm_partial.comp (16 elements an invocation to a partial (mean, M2,
// count)), moments_norm_merge.comp (fixed-order merges of 16 partials, Chan's update, until
// one a sample), moments_norm_forward.comp, moments_norm_backward.comp. Every invocation
// loops at most 16 times whatever the size (lavapipe cuts loops at 65,535 iterations), and
// the reduction order is fixed, so results are bit-identical run to run. Inputs, outputs
// and gradients may be channel-slice views; `stats` (N x 2 x 1 x 1: mu, rstd) and the
// scratch are contiguous.
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

inline constexpr float kMomentsNormEps = 1e-6f;

// Floats of scratch the forward or the backward needs for maps of a's shape.
int64_t moments_norm_scratch_size(const Tensor& a);

void moments_norm_forward(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& ya,
                          const Tensor& yb, const Tensor& stats, const Tensor& scratch,
                          float eps = kMomentsNormEps);

// Gradients by a and b from ga, gb (the gradients by ya, yb), through mu and var:
//   da (+)= rstd * (ga - mean(g) - ya * mean(g * y)), the means over both maps of a sample.
// ya, yb and stats are the forward's outputs. da or db may be undefined to skip it;
// acc_a / acc_b add into them instead of overwriting.
void moments_norm_backward(Recorder& rec, const Tensor& ga, const Tensor& gb, const Tensor& ya,
                           const Tensor& yb, const Tensor& stats, const Tensor& da,
                           const Tensor& db, bool acc_a, bool acc_b, const Tensor& scratch);

}  // namespace occ::ops

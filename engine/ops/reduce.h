#pragma once
// Reductions to a scalar: sum, mean, weighted sum, squared norm, all-finite flag, per-sample
// sums, and the backward of sum / mean / weighted sum. Shaders: shaders/engine/reduce_partial.comp
// (first pass over the tensor), reduce_tree.comp (in-place middle passes),
// reduce_final.comp (last pass, writes the scalar), reduce_backward.comp.
//
// Design: every pass has each invocation sum 16 values as a pairwise tree, so a reduction
// of n elements is ceil(log16(n)) dispatches forming one balanced, fixed-order tree:
// bit-identical results run to run (no atomics), a rounding error that grows like
// log2(n) * 2^-24 * sum|x_i|, and 16 loop iterations per invocation for any n (lavapipe
// truncates an invocation's loops at 65,535 iterations).
//
// The partial sums live in a caller-provided `scratch` tensor (contiguous, at least
// reduce_scratch_size() floats; its contents are clobbered), so a static graph plans it
// like any other buffer. Scalars are written to `out`, a 1-element tensor (which may be an
// element of a bigger one, e.g. `losses.batch(i, 1)` of an N x 1 x 1 x 1 tensor).
// Inputs may be channel-slice views.
#include <vector>

#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// Floats of scratch a reduction over x (or over all of xs) needs.
int64_t reduce_scratch_size(const Tensor& x);
int64_t reduce_scratch_size(const std::vector<Tensor>& xs);

// out = sum of x's elements.
void sum(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch);
// out = sum / numel.
void mean(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch);
// out = sum of x * w, w either x's shape or 1 channel broadcast over x's channels (a mask:
// the losses' sum(m * e); their normaliser sum(m) + 1e-6 is sum(m) plus the constant).
void weighted_sum(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& out,
                  const Tensor& scratch);
// out = sum(x * w) / (sum(w) + eps), the losses' normalised terms (SPEC §5:
// sum(m * e) / (sum m + 1e-6)), with w as in weighted_sum and sum(w) over w's own elements;
// wsum (1 element) receives sum(w) for the backward. Scratch: reduce_scratch_size({x, w}).
void weighted_mean(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& out,
                   const Tensor& wsum, const Tensor& scratch, float eps = 1e-6f);
// out[n] = sum of sample n of x; out is N x 1 x 1 x 1 (contiguous).
void sum_per_sample(Recorder& rec, const Tensor& x, const Tensor& out, const Tensor& scratch);
// out = sum over every tensor of every element squared (Adam's global gradient norm^2).
void sum_squares(Recorder& rec, const std::vector<Tensor>& xs, const Tensor& out,
                 const Tensor& scratch);
// out = 1 if every element of every tensor is finite (no Inf, no NaN), else 0.
void all_finite(Recorder& rec, const std::vector<Tensor>& xs, const Tensor& out,
                const Tensor& scratch);

// dx (+)= g[0] (the backward of sum; g is the 1-element gradient of out).
void sum_backward(Recorder& rec, const Tensor& g, const Tensor& dx, bool accumulate);
// dx (+)= g[0] / numel.
void mean_backward(Recorder& rec, const Tensor& g, const Tensor& dx, bool accumulate);
// dx (+)= g[0] * w (w as in weighted_sum). No gradient flows to w (the losses' masks have
// none).
void weighted_sum_backward(Recorder& rec, const Tensor& g, const Tensor& w, const Tensor& dx,
                           bool accumulate);
// dx (+)= g[0] * w / (wsum[0] + eps), wsum as weighted_mean wrote it (w gets no gradient).
void weighted_mean_backward(Recorder& rec, const Tensor& g, const Tensor& w, const Tensor& wsum,
                            const Tensor& dx, bool accumulate, float eps = 1e-6f);

}  // namespace occ::ops

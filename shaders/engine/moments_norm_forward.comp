#version 450
#extension GL_GOOGLE_include_directive : require
// y_t = (x_t - mu_n) * rstd_n for both maps t = 0, 1, an invocation taking the same element
// of both; (mu, rstd) of each sample from moments_norm_merge.comp. Grid: see
// moments_norm_index.glsl.
#include "common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const bool FLAT = false;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, X0)
TEXELS(1, X1)
TENSOR_BUFFER_WO(2, Y0)
TENSOR_BUFFER_WO(3, Y1)
TEXELS(4, S)
layout(push_constant) uniform PC {
  uint x0_off, x0_cs, x0_ns, x1_off, x1_cs, x1_ns;
  uint y0_off, y0_cs, y0_ns, y1_off, y1_cs, y1_ns;
  uint c, hw, s_off, total;
  float inv_hw, inv_c;
} pc;
#include "moments_norm_index.glsl"

void main() {
  uint n, ch, p;
  if (!element(n, ch, p)) return;
  const float mu = FETCH1(S, pc.s_off + 2u * n), rstd = FETCH1(S, pc.s_off + 2u * n + 1u);
  Y0[pc.y0_off + n * pc.y0_ns + ch * pc.y0_cs + p] =
      (FETCH1(X0, pc.x0_off + n * pc.x0_ns + ch * pc.x0_cs + p) - mu) * rstd;
  Y1[pc.y1_off + n * pc.y1_ns + ch * pc.y1_cs + p] =
      (FETCH1(X1, pc.x1_off + n * pc.x1_ns + ch * pc.x1_cs + p) - mu) * rstd;
}

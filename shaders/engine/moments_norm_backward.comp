#version 450
#extension GL_GOOGLE_include_directive : require
// The gradient by the un-normalised maps t = 0, 1 (an invocation takes the same element of
// both), through mu and var:
//   dx_t (+)= rstd_n * (g_t - mean(g) - xhat_t * mean(g * xhat)),
// the means over both maps of sample n (moments_norm_merge.comp, MODE 1), xhat the
// normalised maps. A map whose gradient is not wanted (want_t = 0) is skipped; ACCUM_t
// adds into dx_t. Grid: see moments_norm_index.glsl.
#include "common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const bool ACCUM0 = false;
layout(constant_id = 1) const bool ACCUM1 = false;
layout(constant_id = 2) const bool FLAT = false;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, G0)
TEXELS(1, G1)
TEXELS(2, Y0)
TEXELS(3, Y1)
TEXELS(4, S)  // (mu, rstd) a sample
TEXELS(5, D)  // (mean g, mean g * xhat) a sample
TENSOR_BUFFER(6, DX0)
TENSOR_BUFFER(7, DX1)
layout(push_constant) uniform PC {
  uint g0_off, g0_cs, g0_ns, g1_off, g1_cs, g1_ns;
  uint y0_off, y0_cs, y0_ns, y1_off, y1_cs, y1_ns;
  uint d0_off, d0_cs, d0_ns, d1_off, d1_cs, d1_ns;
  uint c, hw, s_off, d_off, want0, want1, total;
  float inv_hw, inv_c;
} pc;
#include "moments_norm_index.glsl"

void main() {
  uint n, ch, p;
  if (!element(n, ch, p)) return;
  const float rstd = FETCH1(S, pc.s_off + 2u * n + 1u);
  const float mg = FETCH1(D, pc.d_off + 2u * n), mgx = FETCH1(D, pc.d_off + 2u * n + 1u);
  if (pc.want0 != 0u) {
    const float g = FETCH1(G0, pc.g0_off + n * pc.g0_ns + ch * pc.g0_cs + p);
    const float xh = FETCH1(Y0, pc.y0_off + n * pc.y0_ns + ch * pc.y0_cs + p);
    const float v = rstd * (g - mg - xh * mgx);
    const uint o = pc.d0_off + n * pc.d0_ns + ch * pc.d0_cs + p;
    DX0[o] = ACCUM0 ? DX0[o] + v : v;
  }
  if (pc.want1 != 0u) {
    const float g = FETCH1(G1, pc.g1_off + n * pc.g1_ns + ch * pc.g1_cs + p);
    const float xh = FETCH1(Y1, pc.y1_off + n * pc.y1_ns + ch * pc.y1_cs + p);
    const float v = rstd * (g - mg - xh * mgx);
    const uint o = pc.d1_off + n * pc.d1_ns + ch * pc.d1_cs + p;
    DX1[o] = ACCUM1 ? DX1[o] + v : v;
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// The gradient by the un-normalised map t (gl_GlobalInvocationID.z), through mu and var:
//   dx_t (+)= rstd_n * (g_t - mean(g) - xhat_t * mean(g * xhat)),
// the means over both maps of sample n (moments_norm_merge.comp, MODE 1), xhat the
// normalised maps. A map whose gradient is not wanted (want_t = 0) is skipped; ACCUM_t
// adds into dx_t. Grid: see moments_norm_index.glsl.
#include "common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const bool ACCUM0 = false;
layout(constant_id = 1) const bool ACCUM1 = false;
layout(constant_id = 2) const bool FLAT = false;
TENSOR_BUFFER_RO(0, G0)
TENSOR_BUFFER_RO(1, G1)
TENSOR_BUFFER_RO(2, Y0)
TENSOR_BUFFER_RO(3, Y1)
TENSOR_BUFFER_RO(4, S)  // (mu, rstd) a sample
TENSOR_BUFFER_RO(5, D)  // (mean g, mean g * xhat) a sample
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
  uint n, ch, p, t;
  if (!element(n, ch, p, t)) return;
  if ((t == 0u ? pc.want0 : pc.want1) == 0u) return;
  const float rstd = S[pc.s_off + 2u * n + 1u];
  const float mg = D[pc.d_off + 2u * n], mgx = D[pc.d_off + 2u * n + 1u];
  if (t == 0u) {
    const float g = G0[pc.g0_off + n * pc.g0_ns + ch * pc.g0_cs + p];
    const float xh = Y0[pc.y0_off + n * pc.y0_ns + ch * pc.y0_cs + p];
    const float v = rstd * (g - mg - xh * mgx);
    const uint o = pc.d0_off + n * pc.d0_ns + ch * pc.d0_cs + p;
    DX0[o] = ACCUM0 ? DX0[o] + v : v;
  } else {
    const float g = G1[pc.g1_off + n * pc.g1_ns + ch * pc.g1_cs + p];
    const float xh = Y1[pc.y1_off + n * pc.y1_ns + ch * pc.y1_cs + p];
    const float v = rstd * (g - mg - xh * mgx);
    const uint o = pc.d1_off + n * pc.d1_ns + ch * pc.d1_cs + p;
    DX1[o] = ACCUM1 ? DX1[o] + v : v;
  }
}

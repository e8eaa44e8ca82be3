#version 450
#extension GL_GOOGLE_include_directive : require
// Smoothness L_s backward, one invocation per element of F (a gather, no atomics):
//   dL/dF(p) = gL * [ (sgn(F(p) - F(p-x)) - sgn(F(p+x) - F(p))) * inv_x
//                   + (sgn(F(p) - F(p-y)) - sgn(F(p+y) - F(p))) * inv_y ]
// with the terms that leave the frame dropped, sgn(0) = 0 (d|x|/dx = 0 at 0, SPEC §1),
// inv_x = 1 / (N*2*H*(W-1)) (0 when W = 1) and inv_y likewise.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, F)
TENSOR_BUFFER_RO(1, GLOSS)
TENSOR_BUFFER(2, GF)
layout(push_constant) uniform PC {
  uint f_off, f_cs, f_ns, gloss_off, g_off, g_cs, g_ns;
  uint n, c, h, w, accumulate;
  float inv_x, inv_y;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w, per_n = pc.c * hw;
  if (i >= pc.n * per_n) return;
  uint n = i / per_n, r = i - n * per_n, c = r / hw, p = r - c * hw;
  uint x = p % pc.w, y = p / pc.w;
  uint o = pc.f_off + n * pc.f_ns + c * pc.f_cs + p;
  float v = F[o];
  float gx = 0.0, gy = 0.0;
  if (x > 0u) gx += sign(v - F[o - 1u]);
  if (x + 1u < pc.w) gx -= sign(F[o + 1u] - v);
  if (y > 0u) gy += sign(v - F[o - pc.w]);
  if (y + 1u < pc.h) gy -= sign(F[o + pc.w] - v);
  float gv = GLOSS[pc.gloss_off] * (gx * pc.inv_x + gy * pc.inv_y);
  uint go = pc.g_off + n * pc.g_ns + c * pc.g_cs + p;
  GF[go] = pc.accumulate != 0u ? GF[go] + gv : gv;
}

#version 450
#extension GL_GOOGLE_include_directive : require
// Smoothness L_s backward, one invocation per element of F (a gather, no atomics):
//   dL/dF(p) = gL * [ (wx(p-x) sgn(F(p) - F(p-x)) - wx(p) sgn(F(p+x) - F(p))) * inv_x
//                   + (wy(p-y) sgn(F(p) - F(p-y)) - wy(p) sgn(F(p+y) - F(p))) * inv_y ]
// with the terms that leave the frame dropped, sgn(0) = 0 (d|x|/dx = 0 at 0, SPEC §1),
// inv_x = 1 / (N*2*H*(W-1)) (0 when W = 1) and inv_y likewise. The weights w are 1 with
// edge = 0 (SPEC; I is not read), else exp(-edge * mean_c |dI|) of the same difference
// of the image I of sample n, as in loss_smooth_forward.comp.
#include "common.glsl"
layout(local_size_x = 256) in;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, F)
TEXELS(1, GLOSS)
TENSOR_BUFFER(2, GF)
TEXELS(3, I)
layout(push_constant) uniform PC {
  uint f_off, f_cs, f_ns, gloss_off, g_off, g_cs, g_ns;
  uint n, c, h, w, accumulate;
  float inv_x, inv_y;
  uint i_off, i_cs, i_ns;
  float edge;
} pc;
// As loss_smooth_forward.comp's: exactly 1 without reading I when edge = 0.
float edge_weight(uint n, uint p, uint q) {
  if (pc.edge == 0.0) return 1.0;
  uint b = pc.i_off + n * pc.i_ns;
  float d = 0.0;
  for (uint k = 0u; k < 3u; ++k)
    d += abs(FETCH1(I, b + k * pc.i_cs + q) - FETCH1(I, b + k * pc.i_cs + p));
  return exp(-pc.edge * (d / 3.0));
}
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w, per_n = pc.c * hw;
  if (i >= pc.n * per_n) return;
  uint n = i / per_n, r = i - n * per_n, c = r / hw, p = r - c * hw;
  uint x = p % pc.w, y = p / pc.w;
  uint o = pc.f_off + n * pc.f_ns + c * pc.f_cs + p;
  float v = FETCH1(F, o);
  float gx = 0.0, gy = 0.0;
  if (x > 0u) gx += edge_weight(n, p - 1u, p) * sign(v - FETCH1(F, o - 1u));
  if (x + 1u < pc.w) gx -= edge_weight(n, p, p + 1u) * sign(FETCH1(F, o + 1u) - v);
  if (y > 0u) gy += edge_weight(n, p - pc.w, p) * sign(v - FETCH1(F, o - pc.w));
  if (y + 1u < pc.h) gy -= edge_weight(n, p, p + pc.w) * sign(FETCH1(F, o + pc.w) - v);
  float gv = FETCH1(GLOSS, pc.gloss_off) * (gx * pc.inv_x + gy * pc.inv_y);
  uint go = pc.g_off + n * pc.g_ns + c * pc.g_cs + p;
  GF[go] = pc.accumulate != 0u ? GF[go] + gv : gv;
}

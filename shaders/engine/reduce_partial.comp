#version 450
#extension GL_GOOGLE_include_directive : require
// First pass of a reduction over an NCHW view (engine/ops/reduce.h): invocation j of plane
// q (= n * c + c) sums, as a pairwise tree, the REDUCE_K elements j + k * chunks
// (k < REDUCE_K, those < hw) of that plane and writes P[p_off + q * chunks + j].
// Consecutive invocations read consecutive elements. MODE (specialization constant) 0: x;
// 1: x * w (w's channel stride is 0 for a 1-channel w broadcast over x's channels);
// 2: x * x; 3: 1 where x is not finite (Inf or NaN, tested on the bits), else 0.
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): j < chunks =
// ceil(hw / REDUCE_K), .y: plane q.
#include "common.glsl"
#include "reduce_common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const uint MODE = 0u;
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER_RO(1, W)
TENSOR_BUFFER_WO(2, P)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, w_off, w_cs, w_ns;
  uint c, hw, chunks, p_off;
} pc;
uint xb, wb;
// Term e of the plane, 0 past its end (the load is clamped in range, then discarded).
float term(uint e) {
  uint i = min(e, pc.hw - 1u);
  float a = X[xb + i], t;
  if (MODE == 0u) t = a;
  else if (MODE == 1u) t = a * W[wb + i];
  else if (MODE == 2u) t = a * a;
  else t = (floatBitsToUint(a) & 0x7f800000u) == 0x7f800000u ? 1.0 : 0.0;
  return e < pc.hw ? t : 0.0;
}
void main() {
  uint j = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (j >= pc.chunks) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  xb = pc.x_off + n * pc.x_ns + c * pc.x_cs;
  wb = pc.w_off + n * pc.w_ns + c * pc.w_cs;
  uint s = pc.chunks;
  REDUCE_TREE16(term, j, s, v)
  P[pc.p_off + plane * pc.chunks + j] = v;
}

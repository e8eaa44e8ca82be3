#version 450
#extension GL_GOOGLE_include_directive : require
// The last pass of a reduction: one invocation sums the m <= REDUCE_K remaining partials
// (the same pairwise tree) and writes the scalar: mode 0: out = scale * sum; mode 1
// (all-finite flag over non-finite counts): out = sum == 0 ? 1 : 0.
#include "common.glsl"
#include "reduce_common.glsl"
layout(local_size_x = 1) in;
TENSOR_BUFFER_RO(0, P)
TENSOR_BUFFER_WO(1, OUT)
layout(push_constant) uniform PC {
  uint p_off, m, out_off, mode;
  float scale;
} pc;
float term(uint e) {
  float v = P[pc.p_off + min(e, pc.m - 1u)];
  return e < pc.m ? v : 0.0;
}
void main() {
  uint zero = 0u, one = 1u;
  REDUCE_TREE16(term, zero, one, v)
  OUT[pc.out_off] = pc.mode == 1u ? (v == 0.0 ? 1.0 : 0.0) : pc.scale * v;
}

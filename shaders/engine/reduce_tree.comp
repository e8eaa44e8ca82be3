#version 450
#extension GL_GOOGLE_include_directive : require
// A middle pass of a reduction, in place over m partial sums: invocation j < stride
// (= ceil(m / REDUCE_K)) writes P[j] = pairwise tree of P[j + k * stride], k < REDUCE_K
// (0 past m). In place is safe: the only element of P[0, stride) that invocation j reads is
// its own P[j] (k = 0); every other read is at index >= stride, which nobody writes.
#include "common.glsl"
#include "reduce_common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER(0, P)
layout(push_constant) uniform PC {
  uint p_off, m, stride;
} pc;
float term(uint e) {
  float v = P[pc.p_off + min(e, pc.m - 1u)];
  return e < pc.m ? v : 0.0;
}
void main() {
  uint j = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  if (j >= pc.stride) return;
  uint s = pc.stride;
  REDUCE_TREE16(term, j, s, v)
  P[pc.p_off + j] = v;
}

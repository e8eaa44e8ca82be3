#version 450
#extension GL_GOOGLE_include_directive : require
// Pass 1 of the gradient statistics: each workgroup sums the squares of its
// 256 * per_thread elements (each invocation a fixed strided run: loop-limit safe), then
// reduces in shared memory. Fixed order: bit-identical run to run. NaN/Inf propagate.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, G)
TENSOR_BUFFER_WO(1, P)
layout(push_constant) uniform PC { uint n, per_thread; } pc;
shared float part[256];
void main() {
  uint l = gl_LocalInvocationID.x;
  uint base = gl_WorkGroupID.x * 256u * pc.per_thread;
  float s = 0.0;
  for (uint k = 0u; k < pc.per_thread; ++k) {
    uint i = base + k * 256u + l;
    if (i < pc.n) s += G[i] * G[i];
  }
  part[l] = s;
  barrier();
  for (uint w = 128u; w > 0u; w >>= 1) {
    if (l < w) part[l] += part[l + w];
    barrier();
  }
  if (l == 0u) P[gl_WorkGroupID.x] = part[0];
}

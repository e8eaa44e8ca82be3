#version 450
#extension GL_GOOGLE_include_directive : require
// First pass of the warp's gradient by X: the max |g| of every (n, c) plane of dY, as float
// bits (for non-negative floats the bit pattern orders like the value; NaN sorts above
// +Inf, so a NaN plane is detected later). Each invocation reduces CHUNK elements of one
// plane, then atomicMax into ACC[acc_off + n * C + c] (max is exact and order-free, so
// deterministic). ACC must be zeroed first. Loop work: CHUNK iterations.
#include "common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int CHUNK = 64;
TENSOR_BUFFER_RO(0, G)
layout(std430, set = 0, binding = 1) buffer acc_buf { uint ACC[]; };
layout(push_constant) uniform PC {
  uint g_off, g_cs, g_ns, acc_off, c, hw;
} pc;

void main() {
  const uint k = gl_GlobalInvocationID.x;
  const uint c = gl_GlobalInvocationID.y;
  const uint n = gl_GlobalInvocationID.z;
  const uint p0 = k * uint(CHUNK);
  if (p0 >= pc.hw) return;
  const uint end = min(p0 + uint(CHUNK), pc.hw);
  const uint gb = pc.g_off + n * pc.g_ns + c * pc.g_cs;
  uint m = 0u;
  for (uint p = p0; p < end; ++p) m = max(m, floatBitsToUint(G[gb + p]) & 0x7fffffffu);
  if (m != 0u) atomicMax(ACC[pc.acc_off + n * pc.c + c], m);
}

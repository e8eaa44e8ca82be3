#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of the sum / mean / weighted-sum reductions: dx[n,c,p] (+)= scale * g[0]
// (* w[n,c,p] when weighted; w's channel stride is 0 for a 1-channel w broadcast).
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): pixel, .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, G)
TENSOR_BUFFER_RO(1, W)
TENSOR_BUFFER(2, DX)
layout(push_constant) uniform PC {
  uint g_off, w_off, w_cs, w_ns, dx_off, dx_cs, dx_ns;
  uint c, hw, weighted, accumulate;
  float scale;
} pc;
void main() {
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.hw) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  float v = pc.scale * G[pc.g_off];
  if (pc.weighted != 0u) v *= W[pc.w_off + n * pc.w_ns + c * pc.w_cs + p];
  uint di = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + p;
  DX[di] = pc.accumulate != 0u ? DX[di] + v : v;
}

#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Backward of the sum / mean / weighted-sum / weighted-mean reductions:
// dx[n,c,p] (+)= scale * g[0] (/ (d[0] + eps) when NORMALISED) (* w[n,c,p] when WEIGHTED;
// w's channel stride is 0 for a 1-channel w broadcast). Each invocation writes PER
// consecutive elements of a plane.
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): segment of PER elements of
// the plane (hw = h * w), .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
const uint PER = 8u;  // engine/ops/reduce.cpp: kPer
layout(constant_id = 0) const bool WEIGHTED = false;
layout(constant_id = 1) const bool ACCUMULATE = false;  // dx += instead of dx =
layout(constant_id = 2) const bool NORMALISED = false;
TENSOR_BUFFER_RO(0, G)
TENSOR_BUFFER_RO(1, W)
TENSOR_BUFFER(2, DX)
TENSOR_BUFFER_RO(3, D)
layout(push_constant) uniform PC {
  uint g_off, w_off, w_cs, w_ns, dx_off, dx_cs, dx_ns;
  uint c, hw, d_off;
  float scale, eps;
} pc;
void main() {
  uint p0 = (gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u) * PER;
  uint plane = gl_GlobalInvocationID.y;
  if (p0 >= pc.hw) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  float g = pc.scale * G[pc.g_off];
  if (NORMALISED) g = g / (D[pc.d_off] + pc.eps);
  uint wb = pc.w_off + n * pc.w_ns + c * pc.w_cs, db = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs;
  [[unroll]] for (uint k = 0u; k < PER; ++k) {
    uint p = p0 + k;
    if (p < pc.hw) {
      float v = WEIGHTED ? g * W[wb + p] : g;
      DX[db + p] = ACCUMULATE ? DX[db + p] + v : v;
    }
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// y[n,c,i,j] (+)= x[n,c, clamp(i + oy, 0, hi - 1), clamp(j + ox, 0, wi - 1)]: a window of x
// at offset (oy, ox), the border replicated wherever the window leaves x. Covers copy
// (same size, offset 0), crop (a window inside x) and replicate padding (a window
// reaching past x's right and bottom). Each invocation writes PER consecutive pixels of
// one row (fewer invocations: lavapipe's per-invocation cost dominates such a copy).
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): row segment of y (rows of
// ceil(wo / PER) segments), .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
const uint PER = 8u;  // engine/ops/copy.cpp: kPer
layout(constant_id = 0) const bool ACCUMULATE = false;  // y += instead of y =
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER(1, Y)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, y_off, y_cs, y_ns;
  uint c, hi, wi, ho, wo;
  int oy, ox;
} pc;
void main() {
  uint q = (pc.wo + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.ho * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint i = p / q, j0 = (p - i * q) * PER;
  uint si = uint(clamp(int(i) + pc.oy, 0, int(pc.hi) - 1));
  uint xb = pc.x_off + n * pc.x_ns + c * pc.x_cs + si * pc.wi;
  uint yb = pc.y_off + n * pc.y_ns + c * pc.y_cs + i * pc.wo;
  for (uint k = 0u; k < PER; ++k) {
    uint j = j0 + k;
    if (j >= pc.wo) break;
    float v = X[xb + uint(clamp(int(j) + pc.ox, 0, int(pc.wi) - 1))];
    Y[yb + j] = ACCUMULATE ? Y[yb + j] + v : v;
  }
}

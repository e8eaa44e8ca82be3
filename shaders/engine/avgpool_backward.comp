#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of avgpool_forward.comp: dx[n,c,i,j] (+)= 0.25 * dy[n,c,i/2,j/2], and 0 on an
// odd last row or column that the forward dropped. A gather (deterministic); each
// invocation writes PER consecutive pixels of one row of dx.
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): row segment of dx, .y: plane
// n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
const uint PER = 8u;  // engine/ops/pool.cpp: kPer
layout(constant_id = 0) const bool ACCUMULATE = false;  // dx += instead of dx =
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER(1, DX)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, dx_off, dx_cs, dx_ns;
  uint c, wi, hi, ho, wo;
} pc;
void main() {
  uint q = (pc.wi + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.hi * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint i = p / q, j0 = (p - i * q) * PER;
  uint oi = i >> 1u;
  bool row_in = oi < pc.ho;
  uint gb = pc.dy_off + n * pc.dy_ns + c * pc.dy_cs + oi * pc.wo;
  uint db = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + i * pc.wi;
  for (uint k = 0u; k < PER; ++k) {
    uint j = j0 + k;
    if (j >= pc.wi) break;
    uint oj = j >> 1u;
    float g = row_in && oj < pc.wo ? 0.25 * DY[gb + oj] : 0.0;
    DX[db + j] = ACCUMULATE ? DX[db + j] + g : g;
  }
}

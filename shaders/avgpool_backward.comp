#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of avgpool_forward.comp: dx[n,c,i,j] (+)= 0.25 * dy[n,c,i/2,j/2], and 0 on an
// odd last row or column that the forward dropped. One invocation per dx element (a
// gather: deterministic). gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): input pixel, .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER(1, DX)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, dx_off, dx_cs, dx_ns;
  uint c, wi, hi, ho, wo;
  uint accumulate;
} pc;
void main() {
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.hi * pc.wi) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint i = p / pc.wi, j = p - i * pc.wi;
  uint oi = i >> 1u, oj = j >> 1u;
  float g = 0.0;
  if (oi < pc.ho && oj < pc.wo) g = 0.25 * DY[pc.dy_off + n * pc.dy_ns + c * pc.dy_cs + oi * pc.wo + oj];
  uint di = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + p;
  DX[di] = pc.accumulate != 0u ? DX[di] + g : g;
}

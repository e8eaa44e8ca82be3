#version 450
#extension GL_GOOGLE_include_directive : require
// 2x2 average pooling, stride 2: y[n,c,i,j] = 0.25 * ((x[2i,2j] + x[2i,2j+1]) +
// (x[2i+1,2j] + x[2i+1,2j+1])); y is floor(h/2) x floor(w/2) (an odd last row or column
// is dropped, as avg_pool2d(2) does). Each invocation writes PER consecutive outputs of
// one row. gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): row segment of y,
// .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
const uint PER = 8u;  // engine/ops/pool.cpp: kPer
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER_WO(1, Y)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, y_off, y_cs, y_ns;
  uint c, wi, hi, ho, wo;
} pc;
void main() {
  uint q = (pc.wo + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.ho * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint i = p / q, j0 = (p - i * q) * PER;
  uint r0 = pc.x_off + n * pc.x_ns + c * pc.x_cs + 2u * i * pc.wi, r1 = r0 + pc.wi;
  uint yb = pc.y_off + n * pc.y_ns + c * pc.y_cs + i * pc.wo;
  for (uint k = 0u; k < PER; ++k) {
    uint j = j0 + k;
    if (j >= pc.wo) break;
    uint a = 2u * j;
    Y[yb + j] = 0.25 * ((X[r0 + a] + X[r0 + a + 1u]) + (X[r1 + a] + X[r1 + a + 1u]));
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// Y (+)= X * (1 - M), M a 1-channel mask broadcast over X's channels (the inpainting source
// Q = I (1 - M) of SPEC §5, and its backward into I).
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER_RO(1, M)
TENSOR_BUFFER(2, Y)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, m_off, m_ns, y_off, y_cs, y_ns;
  uint n, c, hw, accumulate;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint per_n = pc.c * pc.hw;
  if (i >= pc.n * per_n) return;
  uint n = i / per_n, r = i - n * per_n, c = r / pc.hw, p = r - c * pc.hw;
  float v = X[pc.x_off + n * pc.x_ns + c * pc.x_cs + p] * (1.0 - M[pc.m_off + n * pc.m_ns + p]);
  uint o = pc.y_off + n * pc.y_ns + c * pc.y_cs + p;
  Y[o] = pc.accumulate != 0u ? Y[o] + v : v;
}

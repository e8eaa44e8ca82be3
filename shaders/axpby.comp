#version 450
#extension GL_GOOGLE_include_directive : require
// y = alpha * a + beta * b (+ y when accumulate), elementwise over an NCHW view. b may be a
// 1-channel tensor broadcast over a's channels (b_channels = 1) or absent (beta = 0 and
// b bound to anything). Mode 1 multiplies instead: y = alpha * a * b.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, A)
TENSOR_BUFFER_RO(1, B)
TENSOR_BUFFER(2, Y)
layout(push_constant) uniform PC {
  uint a_off, b_off, y_off;
  uint n, c, hw;
  uint a_cs, a_ns, b_cs, b_ns, y_cs, y_ns;
  uint b_channels, mode, accumulate;
  float alpha, beta;
} pc;
// Workgroup (x, y): 256 pixels of plane y = n * c + channel (a 2-D grid: a flat one
// passes maxComputeWorkGroupCount on a full-resolution wide tensor).
void main() {
  const uint p = gl_WorkGroupID.x * 256u + gl_LocalInvocationID.x;
  if (p >= pc.hw) return;
  const uint n = gl_WorkGroupID.y / pc.c, c = gl_WorkGroupID.y - n * pc.c;
  uint bc = pc.b_channels == 1u ? 0u : c;
  float a = A[pc.a_off + n * pc.a_ns + c * pc.a_cs + p];
  float b = B[pc.b_off + n * pc.b_ns + bc * pc.b_cs + p];
  float v = pc.mode == 1u ? pc.alpha * a * b : pc.alpha * a + (pc.beta != 0.0 ? pc.beta * b : 0.0);
  uint yi = pc.y_off + n * pc.y_ns + c * pc.y_cs + p;
  Y[yi] = pc.accumulate != 0u ? Y[yi] + v : v;
}

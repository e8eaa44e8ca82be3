#version 450
#extension GL_GOOGLE_include_directive : require
// y = alpha * a + beta * b (+ y when ACCUM), elementwise over an NCHW view. b may be a
// 1-channel tensor broadcast over a's channels (b_channels = 1) or absent (beta = 0 and
// b bound to anything). Mode 1 multiplies instead: y = alpha * a * b.
#include "common.glsl"
layout(local_size_x = 256) in;
// A spec constant, not a push constant: lavapipe would load Y under a runtime flag too.
layout(constant_id = 0) const bool ACCUM = false;
// FLAT: the invocations take the elements of all planes in one flat range (small planes:
// the 2-D grid gives each plane a whole workgroup, 252 of 256 lanes idle on a 2 x 2 level).
layout(constant_id = 1) const bool FLAT = false;
// a and b as R32F uniform texel buffers: a vector gather on lavapipe, where a storage-buffer
// load is a per-lane loop.
TEXELS(0, A)
TEXELS(1, B)
TENSOR_BUFFER(2, Y)
// Y again as R32F texels, for ACCUM's reads (a gather instead of a per-lane loop; each
// invocation reads its own element before it writes it). Any texels without ACCUM.
TEXELS(3, YR)
layout(push_constant) uniform PC {
  uint a_off, b_off, y_off;
  uint n, c, hw;
  uint a_cs, a_ns, b_cs, b_ns, y_cs, y_ns;
  uint b_channels, mode, total;  // total: FLAT's elements (n c hw < 2^24)
  float alpha, beta, inv_hw, inv_c;  // inv_*: 1 / hw, 1 / c for the divisions (div_small)
} pc;

// Without FLAT, workgroup (x, y): 256 pixels of plane y = n * c + channel (a 2-D grid: a
// flat one passes maxComputeWorkGroupCount on a full-resolution wide tensor).
void main() {
  uint p, n, c;
  if (FLAT) {
    const uint e = gl_WorkGroupID.x * 256u + gl_LocalInvocationID.x;
    if (e >= pc.total) return;
    const uint plane = div_small(e, pc.hw, pc.inv_hw);
    p = e - plane * pc.hw;
    n = div_small(plane, pc.c, pc.inv_c);
    c = plane - n * pc.c;
  } else {
    p = gl_WorkGroupID.x * 256u + gl_LocalInvocationID.x;
    if (p >= pc.hw) return;
    n = div_small(gl_WorkGroupID.y, pc.c, pc.inv_c);
    c = gl_WorkGroupID.y - n * pc.c;
  }
  const uint bc = pc.b_channels == 1u ? 0u : c;
  const float a = FETCH1(A, pc.a_off + n * pc.a_ns + c * pc.a_cs + p);
  const float b = FETCH1(B, pc.b_off + n * pc.b_ns + bc * pc.b_cs + p);
  const float v =
      pc.mode == 1u ? pc.alpha * a * b : pc.alpha * a + (pc.beta != 0.0 ? pc.beta * b : 0.0);
  const uint yi = pc.y_off + n * pc.y_ns + c * pc.y_cs + p;
  Y[yi] = ACCUM ? FETCH1(YR, yi) + v : v;
}

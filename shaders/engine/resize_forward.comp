#version 450
#extension GL_GOOGLE_include_directive : require
// Bilinear resize with half-pixel centres: y[n,c,oy,ox] = blend of x around
// (max(0, (oy + 0.5) * ratio_y - 0.5), max(0, (ox + 0.5) * ratio_x - 0.5)), times a
// per-channel value scale (flow mode: channel 0 by scale0, channel 1 by scale1; else 1).
// Each invocation writes PER consecutive outputs of one row (sharing the row taps).
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): row segment of y, .y: plane
// n * c + c.
#include "common.glsl"
#include "resize_axis.glsl"
layout(local_size_x = 256) in;
const uint PER = 8u;  // engine/ops/resize.cpp: kPer
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER_WO(1, Y)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, y_off, y_cs, y_ns;
  uint c, hi, wi, ho, wo;
  float ratio_y, ratio_x, scale0, scale1;
} pc;
void main() {
  uint q = (pc.wo + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.ho * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint oy = p / q, ox0 = (p - oy * q) * PER;
  ResizeTap ty = resize_tap(oy, pc.ratio_y, pc.hi);
  uint base = pc.x_off + n * pc.x_ns + c * pc.x_cs;
  uint r0 = base + ty.i0 * pc.wi, r1 = base + ty.i1 * pc.wi;
  float h1 = ty.l1, h0 = 1.0 - h1;
  float s = c == 0u ? pc.scale0 : (c == 1u ? pc.scale1 : 1.0);
  uint yb = pc.y_off + n * pc.y_ns + c * pc.y_cs + oy * pc.wo;
  for (uint k = 0u; k < PER; ++k) {
    uint ox = ox0 + k;
    if (ox >= pc.wo) break;
    ResizeTap tx = resize_tap(ox, pc.ratio_x, pc.wi);
    float w1 = tx.l1, w0 = 1.0 - w1;
    // PyTorch's order: h0 * (w0 * x00 + w1 * x01) + h1 * (w0 * x10 + w1 * x11).
    float v = h0 * (w0 * X[r0 + tx.i0] + w1 * X[r0 + tx.i1]) +
              h1 * (w0 * X[r1 + tx.i0] + w1 * X[r1 + tx.i1]);
    Y[yb + ox] = v * s;
  }
}

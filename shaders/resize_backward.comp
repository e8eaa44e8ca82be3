#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of resize_forward.comp to its input, as a gather (deterministic, no atomics):
// dx[n,c,iy,ix] (+)= scale_c * sum over the output pixels (oy, ox) whose blend reads
// (iy, ix) of wy(oy, iy) * wx(ox, ix) * dy[n,c,oy,ox] (row sums over ox, then over oy).
// Those outputs form a window [oy_lo, oy_hi] x [ox_lo, ox_hi] found from the inverse of the
// (monotone) source position, widened by one on each side against rounding;
// resize_weight() is exactly the forward's weight, 0 outside the footprint. Each
// invocation does PER consecutive pixels of one row of dx (specialization constant; the
// host picks 1 where the windows would bring an invocation near the loop limit, and
// bounds the total below 50,000 iterations).
// gl_GlobalInvocationID.x (+ .z, folded: engine/ops/grid.h): row segment of dx, .y: plane
// n * c + c.
#include "common.glsl"
#include "resize_axis.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const uint PER = 8u;
layout(constant_id = 1) const bool ACCUMULATE = false;  // dx += instead of dx =
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER(1, DX)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, dx_off, dx_cs, dx_ns;
  uint c, hi, wi, ho, wo;
  float ratio_y, ratio_x, scale0, scale1;
} pc;

// Outputs o whose taps can include input i: i0(o) in [i - 1, i] (or any o past the end
// when i is the last index, where taps clamp).
void window(uint i, float ratio, uint in_size, uint out_size, out uint lo, out uint hi) {
  float a = (float(i) - 0.5) / ratio - 0.5;
  float b = (float(i) + 1.5) / ratio - 0.5;
  int l = int(floor(a)) - 1;
  int h = i + 1u >= in_size ? int(out_size) - 1 : int(ceil(b)) + 1;
  lo = uint(max(l, 0));
  hi = uint(min(h, int(out_size) - 1));
}

void main() {
  uint q = (pc.wi + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.hi * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint iy = p / q, ix0 = (p - iy * q) * PER;
  uint y_lo, y_hi;
  window(iy, pc.ratio_y, pc.hi, pc.ho, y_lo, y_hi);
  uint base = pc.dy_off + n * pc.dy_ns + c * pc.dy_cs;
  uint db = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + iy * pc.wi;
  float s = c == 0u ? pc.scale0 : (c == 1u ? pc.scale1 : 1.0);
  for (uint k = 0u; k < PER; ++k) {
    uint ix = ix0 + k;
    if (ix >= pc.wi) break;
    uint x_lo, x_hi;
    window(ix, pc.ratio_x, pc.wi, pc.wo, x_lo, x_hi);
    float acc = 0.0;
    for (uint oy = y_lo; oy <= y_hi; ++oy) {
      float wy = resize_weight(oy, iy, pc.ratio_y, pc.hi);
      if (wy == 0.0) continue;
      float row = 0.0;
      for (uint ox = x_lo; ox <= x_hi; ++ox) {
        float wx = resize_weight(ox, ix, pc.ratio_x, pc.wi);
        if (wx != 0.0) row += wx * DY[base + oy * pc.wo + ox];
      }
      acc += wy * row;
    }
    DX[db + ix] = ACCUMULATE ? DX[db + ix] + s * acc : s * acc;
  }
}

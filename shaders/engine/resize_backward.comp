#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of resize_forward.comp to its input, as a gather (deterministic, no atomics):
// dx[n,c,iy,ix] (+)= scale_c * sum over the output pixels (oy, ox) whose blend reads
// (iy, ix) of wy(oy, iy) * wx(ox, ix) * dy[n,c,oy,ox] (row sums over ox, then over oy).
// Those outputs form a window [oy_lo, oy_hi] x [ox_lo, ox_hi] (window() below);
// resize_weight() is exactly the forward's weight. Each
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

// The outputs o whose blend reads input i: i0(o) is nondecreasing in o, so they are the
// run from the first o with s(o) > i - 1 to the last with s(o) < i + 1 (all the rest when
// i is the last index, where taps clamp). The real-valued bounds give the run up to float
// rounding (an error of at most one index at these sizes); one check at each end against
// the forward's own taps makes it exact (an o whose weight on i is 0 may be in or out).
bool reads(int o, uint i, float ratio, uint in_size) {
  return resize_weight(uint(o), i, ratio, in_size) != 0.0;
}
void window(uint i, float ratio, uint in_size, uint out_size, out uint lo, out uint hi) {
  int last = int(out_size) - 1;
  int l = clamp(int(floor((float(i) - 0.5) / ratio - 0.5)) + 1, 0, last);
  if (l > 0 && reads(l - 1, i, ratio, in_size)) --l;
  int h = last;
  if (i + 1u < in_size) {
    h = clamp(int(ceil((float(i) + 1.5) / ratio - 0.5)) - 1, 0, last);
    if (h < last && reads(h + 1, i, ratio, in_size)) ++h;
  }
  lo = uint(l);
  hi = uint(h);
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

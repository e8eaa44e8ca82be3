#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of copy_window.comp, as a gather: dx[n,c,i,j] (+)= sum of dy[n,c,r,s] over the
// window pixels (r, s) that read (i, j), i.e. clamp(r + oy, 0, hi - 1) == i and
// clamp(s + ox, 0, wi - 1) == j. Interior pixels have at most one such (r, s); edge pixels
// of a replicate padding collect the whole replicated run (summed in a fixed order: each
// row's run, then the rows); pixels outside a crop get 0. Each invocation does PER
// consecutive pixels of one row (specialization constant; the host picks 1 where long runs
// would bring an invocation near the loop limit). gl_GlobalInvocationID.x (+ .z, folded:
// engine/ops/grid.h): row segment of dx, .y: plane n * c + c.
#include "common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const uint PER = 8u;
layout(constant_id = 1) const bool ACCUMULATE = false;  // dx += instead of dx =
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER(1, DX)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, dx_off, dx_cs, dx_ns;
  uint c, hi, wi, ho, wo;
  int oy, ox;
} pc;
// The window indices r in [lo, hi] with clamp(r + o, 0, in - 1) == i.
void run(int i, int o, int in_size, int out_size, out int lo, out int hi) {
  lo = i == 0 ? 0 : i - o;
  hi = i == in_size - 1 ? out_size - 1 : i - o;
  lo = max(lo, 0);
  hi = min(hi, out_size - 1);
}
void main() {
  uint q = (pc.wi + PER - 1u) / PER;
  uint p = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  uint plane = gl_GlobalInvocationID.y;
  if (p >= pc.hi * q) return;
  uint n = plane / pc.c, c = plane - n * pc.c;
  uint i = p / q, j0 = (p - i * q) * PER;
  int r0, r1;
  run(int(i), pc.oy, int(pc.hi), int(pc.ho), r0, r1);
  uint base = pc.dy_off + n * pc.dy_ns + c * pc.dy_cs;
  uint db = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + i * pc.wi;
  for (uint k = 0u; k < PER; ++k) {
    uint j = j0 + k;
    if (j >= pc.wi) break;
    int s0, s1;
    run(int(j), pc.ox, int(pc.wi), int(pc.wo), s0, s1);
    float acc = 0.0;
    for (int r = r0; r <= r1; ++r) {
      float row = 0.0;
      for (int s = s0; s <= s1; ++s) row += DY[base + uint(r) * pc.wo + uint(s)];
      acc += row;
    }
    DX[db + j] = ACCUMULATE ? DX[db + j] + acc : acc;
  }
}

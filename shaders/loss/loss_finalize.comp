#version 450
#extension GL_GOOGLE_include_directive : require
// Second pass of every loss reduction: adds the per-workgroup partials
// P[(dir * groups + g) * 2 + {0, 1}] of both directions in a fixed order (each of the 64
// invocations sums a strided run of groups / 64 partials, then a tree) and writes the
// loss value L[0] and the saved normalisers NORM[0..1].
//   mode 0 (normalised):  L = sum_dir S0 / (S1 + 1e-6), NORM[dir] = S1 + 1e-6, and the
//                         numerators NORM[2 + dir] = S0 (a data-parallel run adds every
//                         rank's numerators and normalisers: train/batch_sums.h)
//   mode 1 (means):       L = sum_dir S0 * inv0 + S1 * inv1 (fixed element counts),
//                         NORM = (inv0, inv1)
#include "common.glsl"
#include "loss_common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, P)
TENSOR_BUFFER_WO(1, L)
TENSOR_BUFFER_WO(2, NORM)
layout(push_constant) uniform PC {
  uint p_off, l_off, norm_off, groups, mode;
  float inv0, inv1;
} pc;
shared vec4 red[64];
void main() {
  uint l = gl_LocalInvocationID.x;
  vec4 s = vec4(0.0);
  for (uint g = l; g < pc.groups; g += 64u) {
    uint f = pc.p_off + g * 2u, b = pc.p_off + (pc.groups + g) * 2u;
    s += vec4(P[f], P[f + 1u], P[b], P[b + 1u]);
  }
  red[l] = s;
  barrier();
  for (uint h = 32u; h > 0u; h >>= 1) {
    if (l < h) red[l] += red[l + h];
    barrier();
  }
  if (l == 0u) {
    vec4 t = red[0];
    if (pc.mode == 0u) {
      float df = t.y + 1e-6, db = t.w + 1e-6;
      L[pc.l_off] = t.x / df + t.z / db;
      NORM[pc.norm_off] = df;
      NORM[pc.norm_off + 1u] = db;
      NORM[pc.norm_off + 2u] = t.x;
      NORM[pc.norm_off + 3u] = t.z;
    } else {
      L[pc.l_off] = (t.x * pc.inv0 + t.y * pc.inv1) + (t.z * pc.inv0 + t.w * pc.inv1);
      NORM[pc.norm_off] = pc.inv0;
      NORM[pc.norm_off + 1u] = pc.inv1;
    }
  }
}

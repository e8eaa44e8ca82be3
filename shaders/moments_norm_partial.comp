#version 450
#extension GL_GOOGLE_include_directive : require
// First pass of the per-sample moments of two maps taken together (engine/ops/moments_norm.h).
// Invocation j of plane q = (n * 2 + t) * c + ch (t: map 0 or 1) takes the REDUCE_K = 16
// elements j + k * chunks (k < 16, those < hw) of that plane and writes one partial triple
// at P[p_off + 3 * (q * chunks + j)]:
//   MODE 0 (forward):  (mean, M2, count) of x, M2 = sum (x - mean)^2 (two passes over the
//                      16 values: no cancellation as with sum x^2 - (sum x)^2 / count);
//   MODE 1 (backward): (sum g, sum g * xhat, count) with g the gradient by the normalised map
//                      and xhat the normalised map.
// A sample's partials are contiguous (planes n * 2c ... n * 2c + 2c - 1), so the merge
// passes (moments_norm_merge.comp) reduce each sample's range. No loops: 16 loads each.
#include "common.glsl"
#include "reduce_common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const uint MODE = 0u;
TENSOR_BUFFER_RO(0, X0)  // MODE 0: map 0; MODE 1: the gradient by normalised map 0
TENSOR_BUFFER_RO(1, X1)  // map 1 / the gradient by normalised map 1
TENSOR_BUFFER_RO(2, Y0)  // MODE 1: normalised map 0 (unused in MODE 0)
TENSOR_BUFFER_RO(3, Y1)  // MODE 1: normalised map 1
TENSOR_BUFFER_WO(4, P)
layout(push_constant) uniform PC {
  uint x0_off, x0_cs, x0_ns, x1_off, x1_cs, x1_ns;
  uint y0_off, y0_cs, y0_ns, y1_off, y1_cs, y1_ns;
  uint c, hw, chunks, p_off;
} pc;

uint xb, yb, t;
float xval(uint e) {
  const uint i = min(e, pc.hw - 1u);  // clamped in range; past the end is masked by the caller
  return t == 0u ? X0[xb + i] : X1[xb + i];
}
float yval(uint e) {
  const uint i = min(e, pc.hw - 1u);
  return t == 0u ? Y0[yb + i] : Y1[yb + i];
}
float valid(uint e) { return e < pc.hw ? 1.0 : 0.0; }

float x_masked(uint e) { return valid(e) * xval(e); }
float gx_masked(uint e) { return valid(e) * xval(e) * yval(e); }
float count_of(uint e) { return valid(e); }

float mean_;
float dev2(uint e) {
  const float d = xval(e) - mean_;
  return valid(e) * d * d;
}

void main() {
  const uint j = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  const uint q = gl_GlobalInvocationID.y;
  if (j >= pc.chunks) return;
  const uint two_c = 2u * pc.c;
  const uint n = q / two_c, r = q - n * two_c;
  t = r / pc.c;
  const uint ch = r - t * pc.c;
  xb = t == 0u ? pc.x0_off + n * pc.x0_ns + ch * pc.x0_cs : pc.x1_off + n * pc.x1_ns + ch * pc.x1_cs;
  yb = t == 0u ? pc.y0_off + n * pc.y0_ns + ch * pc.y0_cs : pc.y1_off + n * pc.y1_ns + ch * pc.y1_cs;
  const uint s = pc.chunks;
  REDUCE_TREE16(count_of, j, s, cnt)
  vec3 res;
  if (MODE == 0u) {
    REDUCE_TREE16(x_masked, j, s, sum)
    mean_ = cnt > 0.0 ? sum / cnt : 0.0;
    REDUCE_TREE16(dev2, j, s, m2)
    res = vec3(mean_, m2, cnt);
  } else {
    REDUCE_TREE16(x_masked, j, s, sg)
    REDUCE_TREE16(gx_masked, j, s, sgx)
    res = vec3(sg, sgx, cnt);
  }
  const uint o = pc.p_off + 3u * (q * pc.chunks + j);
  P[o] = res.x;
  P[o + 1u] = res.y;
  P[o + 2u] = res.z;
}

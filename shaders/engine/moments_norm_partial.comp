#version 450
#extension GL_GOOGLE_include_directive : require
// First pass of the per-sample moments of two maps taken together (engine/ops/moments_norm.h).
// Sample n (gl_GlobalInvocationID.y) is the sequence of L = 2 * c * hw values: map 0's
// c * hw, then map 1's. Invocation j < stride = ceil(L / 16) takes the REDUCE_K = 16
// elements j + k * stride (k < 16, those < L) and writes one partial triple at
// P[p_off + 3 * (n * stride + j)]:
//   MODE 0 (forward):  (mean, M2, count) of x, M2 = sum (x - mean)^2 (two passes over the
//                      16 values: no cancellation as with sum x^2 - (sum x)^2 / count);
//   MODE 1 (backward): (sum g, sum g * xhat, count) with g the gradient by the normalised map
//                      and xhat the normalised map.
// One flat range a sample, whatever the planes' size (a workgroup a plane would leave most
// lanes idle on the decoder's 1 x 1 ... 16 x 16 levels). No loops: 16 loads each.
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
  uint c, hw, stride, p_off;
  float inv_hw;  // 1 / hw for div_small
} pc;

uint n_, chw_, len_;
// Element e of the sample (clamped in range; past the end is masked by the callers).
float load(uint e, bool second) {
  e = min(e, len_ - 1u);
  const uint t = e >= chw_ ? 1u : 0u;
  const uint r = e - t * chw_;
  const uint ch = div_small(r, pc.hw, pc.inv_hw), p = r - ch * pc.hw;
  if (!second)
    return t == 0u ? X0[pc.x0_off + n_ * pc.x0_ns + ch * pc.x0_cs + p]
                   : X1[pc.x1_off + n_ * pc.x1_ns + ch * pc.x1_cs + p];
  return t == 0u ? Y0[pc.y0_off + n_ * pc.y0_ns + ch * pc.y0_cs + p]
                 : Y1[pc.y1_off + n_ * pc.y1_ns + ch * pc.y1_cs + p];
}
float valid(uint e) { return e < len_ ? 1.0 : 0.0; }
float x_masked(uint e) { return valid(e) * load(e, false); }
float gx_masked(uint e) { return valid(e) * load(e, false) * load(e, true); }
float mean_;
float dev2(uint e) {
  const float d = load(e, false) - mean_;
  return valid(e) * d * d;
}

void main() {
  const uint j = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  n_ = gl_GlobalInvocationID.y;
  if (j >= pc.stride) return;
  chw_ = pc.c * pc.hw;
  len_ = 2u * chw_;
  const uint s = pc.stride;
  // Elements j, j + s, ... below len_: one integer division a lane.
  const float cnt = float(min(REDUCE_K, (len_ - 1u - j) / s + 1u));
  vec3 res;
  if (MODE == 0u) {
    REDUCE_TREE16(x_masked, j, s, sum)
    mean_ = sum / cnt;
    REDUCE_TREE16(dev2, j, s, m2)
    res = vec3(mean_, m2, cnt);
  } else {
    REDUCE_TREE16(x_masked, j, s, sg)
    REDUCE_TREE16(gx_masked, j, s, sgx)
    res = vec3(sg, sgx, cnt);
  }
  const uint o = pc.p_off + 3u * (n_ * pc.stride + j);
  P[o] = res.x;
  P[o + 1u] = res.y;
  P[o + 2u] = res.z;
}

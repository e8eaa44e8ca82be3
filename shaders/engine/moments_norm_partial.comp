#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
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
// The maps as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop (and both maps' values are fetched, then selected).
TEXELS(0, X0)  // MODE 0: map 0; MODE 1: the gradient by normalised map 0
TEXELS(1, X1)  // map 1 / the gradient by normalised map 1
TEXELS(2, Y0)  // MODE 1: normalised map 0 (unused in MODE 0)
TEXELS(3, Y1)  // MODE 1: normalised map 1
TENSOR_BUFFER_WO(4, P)
layout(push_constant) uniform PC {
  uint x0_off, x0_cs, x0_ns, x1_off, x1_cs, x1_ns;
  uint y0_off, y0_cs, y0_ns, y1_off, y1_cs, y1_ns;
  uint c, hw, stride, p_off;
  float inv_hw;  // 1 / hw for div_small
} pc;

// The invocation's 16 elements, each fetched once (MODE 0's two passes read them here):
// xs_[k] = element j + k * stride (0 past L), ys_[k] its normalised value (MODE 1).
float xs_[REDUCE_K], ys_[REDUCE_K];
float x_at(uint k) { return xs_[k]; }
float gx_at(uint k) { return xs_[k] * ys_[k]; }
float mean_;
float valid_[REDUCE_K];
float dev2_at(uint k) {
  const float d = xs_[k] - mean_;
  return valid_[k] * d * d;
}

void main() {
  const uint j = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  const uint n = gl_GlobalInvocationID.y;
  if (j >= pc.stride) return;
  const uint chw = pc.c * pc.hw, len = 2u * chw;
  const uint s = pc.stride;
  [[unroll]] for (uint k = 0u; k < REDUCE_K; ++k) {
    const uint e = min(j + k * s, len - 1u);
    const uint t = e >= chw ? 1u : 0u;
    const uint r = e - t * chw;
    const uint ch = div_small(r, pc.hw, pc.inv_hw), p = r - ch * pc.hw;
    valid_[k] = j + k * s < len ? 1.0 : 0.0;
    const float x0 = FETCH1(X0, pc.x0_off + n * pc.x0_ns + ch * pc.x0_cs + p);
    const float x1 = FETCH1(X1, pc.x1_off + n * pc.x1_ns + ch * pc.x1_cs + p);
    xs_[k] = valid_[k] * (t == 0u ? x0 : x1);
    if (MODE == 1u) {
      const float y0 = FETCH1(Y0, pc.y0_off + n * pc.y0_ns + ch * pc.y0_cs + p);
      const float y1 = FETCH1(Y1, pc.y1_off + n * pc.y1_ns + ch * pc.y1_cs + p);
      ys_[k] = t == 0u ? y0 : y1;
    }
  }
  // Elements j, j + s, ... below len: one integer division a lane.
  const float cnt = float(min(REDUCE_K, (len - 1u - j) / s + 1u));
  vec3 res;
  if (MODE == 0u) {
    REDUCE_TREE16(x_at, 0u, 1u, sum)
    mean_ = sum / cnt;
    REDUCE_TREE16(dev2_at, 0u, 1u, m2)
    res = vec3(mean_, m2, cnt);
  } else {
    REDUCE_TREE16(x_at, 0u, 1u, sg)
    REDUCE_TREE16(gx_at, 0u, 1u, sgx)
    res = vec3(sg, sgx, cnt);
  }
  const uint o = pc.p_off + 3u * (n * pc.stride + j);
  P[o] = res.x;
  P[o + 1u] = res.y;
  P[o + 2u] = res.z;
}

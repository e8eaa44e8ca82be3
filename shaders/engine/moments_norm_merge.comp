#version 450
#extension GL_GOOGLE_include_directive : require
// Merge pass of the per-sample moments (engine/ops/moments_norm.h): for sample n
// (gl_GlobalInvocationID.y), invocation i < stride = ceil(m / 16) merges the partial triples
// i + k * stride (k < 16, those < m) of the sample's range, in order of k, into triple i
// (in place: triple i is read only by invocation i). Repeated until m <= 16; the FINAL
// pass (one invocation a sample) writes the sample's result instead:
//   MODE 0: triples (mean, M2, count), merged by Chan et al.'s pairwise update;
//           S[s_off + 2n] = mu, S[s_off + 2n + 1] = 1 / sqrt(M2 / count + eps).
//   MODE 1: triples (sum g, sum g * xhat, count), added;
//           S[s_off + 2n] = sum g / count, S[s_off + 2n + 1] = sum g * xhat / count.
// Every order is fixed: bit-identical results run to run. 16 loop iterations at most.
#include "common.glsl"
#include "reduce_common.glsl"
layout(local_size_x = 256) in;
layout(constant_id = 0) const uint MODE = 0u;
layout(constant_id = 1) const bool FINAL = false;
TENSOR_BUFFER(0, P)
TENSOR_BUFFER_WO(1, S)
layout(push_constant) uniform PC {
  uint p_off, sample_stride, m, stride, s_off;  // sample_stride: floats between samples' ranges
  float eps;
} pc;

void main() {
  const uint i = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
  const uint n = gl_GlobalInvocationID.y;
  if (i >= pc.stride) return;
  const uint base = pc.p_off + n * pc.sample_stride;
  vec3 acc = vec3(0.0);
  for (uint k = 0u; k < REDUCE_K; ++k) {
    const uint e = i + k * pc.stride;
    if (e >= pc.m) break;
    const vec3 v = vec3(P[base + 3u * e], P[base + 3u * e + 1u], P[base + 3u * e + 2u]);
    if (MODE == 0u) {
      const float cnt = acc.z + v.z;
      if (v.z > 0.0) {
        const float delta = v.x - acc.x;
        const float f = v.z / cnt;
        acc = vec3(acc.x + delta * f, acc.y + v.y + delta * delta * acc.z * f, cnt);
      }
    } else {
      acc += v;
    }
  }
  if (FINAL) {
    if (MODE == 0u) {
      S[pc.s_off + 2u * n] = acc.x;
      S[pc.s_off + 2u * n + 1u] = 1.0 / sqrt(max(acc.y, 0.0) / acc.z + pc.eps);
    } else {
      S[pc.s_off + 2u * n] = acc.x / acc.z;
      S[pc.s_off + 2u * n + 1u] = acc.y / acc.z;
    }
    return;
  }
  P[base + 3u * i] = acc.x;
  P[base + 3u * i + 1u] = acc.y;
  P[base + 3u * i + 2u] = acc.z;
}

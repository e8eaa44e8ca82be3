#version 450
#extension GL_GOOGLE_include_directive : require
// conv2d weight/bias gradient, pass 2 of 2: out[e] (+)= sum over chunks c = 0.. in order of
// partial[c * n_entries + e]. Entries e < n_w go to dW, the next cout to dB.
// Loops: n_chunks per invocation.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, P)
TENSOR_BUFFER(1, DW)
TENSOR_BUFFER(2, DB)
layout(push_constant) uniform PC {
  uint p_off, dw_off, db_off, n_w, n_entries, n_chunks, accumulate;
} pc;
void main() {
  uint e = gl_GlobalInvocationID.x;
  if (e >= pc.n_entries) return;
  float s = 0.0;
  for (uint c = 0; c < pc.n_chunks; ++c) s += P[pc.p_off + c * pc.n_entries + e];
  if (e < pc.n_w) {
    uint i = pc.dw_off + e;
    DW[i] = pc.accumulate != 0u ? DW[i] + s : s;
  } else {
    uint i = pc.db_off + e - pc.n_w;
    DB[i] = pc.accumulate != 0u ? DB[i] + s : s;
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// conv2d weight/bias gradient, pass 2 of 2: out[e] (+)= sum over chunks c = 0.. in order of
// partial[c * n_entries + e]. Entries e < n_w go to dW, the next cout to dB. With taps > 1
// the partials hold only the centre tap of each k x k kernel (a dilated conv reduced to
// 1x1, see conv2d_pack_weights.comp): one invocation per dW element, the other taps'
// gradient is exactly 0.
// Loops: n_chunks per invocation.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, P)
TENSOR_BUFFER(1, DW)
TENSOR_BUFFER(2, DB)
layout(push_constant) uniform PC {
  uint p_off, dw_off, db_off, n_w, n_entries, n_chunks, accumulate, taps, centre;
} pc;
void main() {
  uint e = gl_GlobalInvocationID.x;
  const uint n_out = pc.n_w * pc.taps;  // dW elements
  if (e >= n_out + (pc.n_entries - pc.n_w)) return;
  if (e < n_out && e % pc.taps != pc.centre) {  // an off-centre tap of a reduced conv
    if (pc.accumulate == 0u) DW[pc.dw_off + e] = 0.0;
    return;
  }
  const uint src = e < n_out ? e / pc.taps : e - n_out + pc.n_w;
  float s = 0.0;
  for (uint c = 0; c < pc.n_chunks; ++c) s += P[pc.p_off + c * pc.n_entries + src];
  if (e < n_out) {
    uint i = pc.dw_off + e;
    DW[i] = pc.accumulate != 0u ? DW[i] + s : s;
  } else {
    uint i = pc.db_off + src - pc.n_w;
    DB[i] = pc.accumulate != 0u ? DB[i] + s : s;
  }
}

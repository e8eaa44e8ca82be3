#version 450
#extension GL_GOOGLE_include_directive : require
// Repacks OIHW conv weights (cout x cin x k x k) for conv2d_conv.comp. With C = 8 m output
// channels a block, element
//   packed[(((((ob * ncb + cb) * kk + t) * m + mm) * 8 + l) * 8 + c] = w[o][8 cb + c][t]
// for output channel o = ob * C + 8 mm + l and tap t = ky * k + kx; 0 past the channel
// counts. Lane l of a subgroup then loads 32 bytes (8 input channels of output channel
// 8 mm + l) per (cb, t, mm). With transpose = 1 it packs the weights of the transposed
// conv (the gradient by the input, as a stride-1 conv of dy): output and input channels
// swap and the taps flip, w'[o][i][t] = w[i][o][kk - 1 - t]. With src_kk != kk (then
// kk = 1) it packs only tap `centre` of k x k source weights: a dilated conv whose
// off-centre taps all land in the zero padding is a 1x1 conv with the centre weights.
#include "common.glsl"
// One workgroup per (ob, cb, t, mm) block of 64 values (x = t * m + mm, y = cb, z = ob): the
// index arithmetic is per workgroup (uniform), not a chain of divisions per element.
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, Wt)
TENSOR_BUFFER_WO(1, Pk)
layout(push_constant) uniform PC {
  uint w_off, p_off, cout, cin, kk, m, ncb, transpose, src_kk, centre;
} pc;
void main() {
  const uint lid = gl_LocalInvocationID.x, l = lid / 8u, c = lid % 8u;
  const uint t = gl_WorkGroupID.x / pc.m, mm = gl_WorkGroupID.x - t * pc.m;
  const uint cb = gl_WorkGroupID.y, ob = gl_WorkGroupID.z;
  const uint i = (((ob * pc.ncb + cb) * pc.kk + t) * pc.m + mm) * 64u + lid;
  const uint o = (ob * pc.m + mm) * 8u + l, ci = cb * 8u + c;
  // cout/cin are those of the packed (possibly transposed) conv.
  float v = 0.0;
  if (o < pc.cout && ci < pc.cin) {
    const uint st = pc.src_kk != pc.kk ? pc.centre : pc.transpose == 0u ? t : pc.kk - 1u - t;
    if (pc.transpose == 0u)
      v = Wt[pc.w_off + (o * pc.cin + ci) * pc.src_kk + st];
    else
      v = Wt[pc.w_off + (ci * pc.cout + o) * pc.src_kk + st];
  }
  Pk[pc.p_off + i] = v;
}

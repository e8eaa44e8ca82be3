#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_control_flow_attributes : require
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
// An invocation writes the 8 input channels of one (ob, cb, t, mm, l) with one 32-byte
// store (x = (t * m + mm) * 8 + l, y = cb, z = ob): lavapipe's storage-buffer store is a
// per-lane loop, so one wide store costs what one float did.
layout(local_size_x = 64) in;
// The weights as an R32F uniform texel buffer (a vector gather, not a per-lane loop).
TEXELS(0, Wt)
layout(std430, set = 0, binding = 1) writeonly buffer P_buf { u64vec4 Pk[]; };
layout(push_constant) uniform PC {
  uint w_off, p_off8, cout, cin, kk, m, ncb, transpose, src_kk, centre;
} pc;
void main() {
  const uint gx = gl_GlobalInvocationID.x;
  if (gx >= pc.kk * pc.m * 8u) return;
  const uint l = gx % 8u, tm = gx / 8u, t = tm / pc.m, mm = tm - t * pc.m;
  const uint cb = gl_WorkGroupID.y, ob = gl_WorkGroupID.z;
  const uint o = (ob * pc.m + mm) * 8u + l;
  // cout/cin are those of the packed (possibly transposed) conv.
  const uint st = pc.src_kk != pc.kk ? pc.centre : pc.transpose == 0u ? t : pc.kk - 1u - t;
  float v[8];
  [[unroll]] for (int c = 0; c < 8; ++c) {
    const uint ci = cb * 8u + uint(c);
    const bool ok = o < pc.cout && ci < pc.cin;
    const uint idx = pc.transpose == 0u ? (o * pc.cin + ci) * pc.src_kk + st
                                        : (ci * pc.cout + o) * pc.src_kk + st;
    const float w = FETCH1(Wt, ok ? pc.w_off + idx : 0u);
    v[c] = ok ? w : 0.0;
  }
  u64vec4 q;
  [[unroll]] for (int k = 0; k < 4; ++k)
    q[k] = packUint2x32(uvec2(floatBitsToUint(v[2 * k]), floatBitsToUint(v[2 * k + 1])));
  Pk[pc.p_off8 + ((((ob * pc.ncb + cb) * pc.kk + t) * pc.m + mm) * 8u + l)] = q;
}

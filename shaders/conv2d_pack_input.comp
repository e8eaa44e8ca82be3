#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_control_flow_attributes : require
// Packs a conv input (any NCHW view) into the layout the register-blocked conv kernel
// reads: zero-padded, channels in groups of 8 (32 bytes a pixel, two RGBA32F texels),
//   packed[(((n * ncb + cb) * hp + u) * wp + v) * 8 + c] = src[n][8 cb + c][t / up][s / up]
// with t = u - pad, s = v - pad, where t, s >= 0, divisible by `up` and inside the source,
// else 0 (also for channels past c). up = 2 inserts zeros between the rows and columns of
// the source: the input of a stride-2 conv's gradient as a stride-1 conv. When lrelu_grad
// is set the value is multiplied by LReLU'(y) (y a view of the source's shape), so the
// fused LReLU's backward costs nothing extra.
#include "common.glsl"
layout(local_size_x = 64) in;
// Sources read as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
layout(set = 0, binding = 0) uniform samplerBuffer S;
layout(set = 0, binding = 1) uniform samplerBuffer Yf;
// One 32-byte store a pixel: lavapipe's storage-buffer store is a per-lane loop, so the
// widest store (u64vec4) halves its cost per float.
layout(std430, set = 0, binding = 2) writeonly buffer P_buf { u64vec4 Pk[]; };
layout(push_constant) uniform PC {
  uint s_off, s_cs, s_ns, y_off, y_cs, y_ns, p_off8;
  uint n, c, h, w, ncb, hp, wp, pad, up, lrelu_grad;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint plane = pc.hp * pc.wp;
  if (i >= pc.n * pc.ncb * plane) return;
  uint nc = i / plane, r = i - nc * plane, u = r / pc.wp, v = r - u * pc.wp;
  uint n = nc / pc.ncb, cb = nc - n * pc.ncb;
  int t = int(u) - int(pc.pad), s = int(v) - int(pc.pad);
  float val[8] = float[8](0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
  int up = int(pc.up);
  if (t >= 0 && s >= 0 && t % up == 0 && s % up == 0 && t / up < int(pc.h) &&
      s / up < int(pc.w)) {
    uint px = uint(t / up) * pc.w + uint(s / up);
    for (uint c = 0; c < 8u; ++c) {
      uint ch = cb * 8u + c;
      if (ch >= pc.c) break;
      float x = texelFetch(S, int(pc.s_off + n * pc.s_ns + ch * pc.s_cs + px)).x;
      if (pc.lrelu_grad != 0u)
        x *= lrelu_grad_from_output(texelFetch(Yf, int(pc.y_off + n * pc.y_ns + ch * pc.y_cs + px)).x);
      val[c] = x;
    }
  }
  u64vec4 q;
  [[unroll]] for (int k = 0; k < 4; ++k)
    q[k] = packUint2x32(uvec2(floatBitsToUint(val[2 * k]), floatBitsToUint(val[2 * k + 1])));
  Pk[pc.p_off8 + i] = q;
}

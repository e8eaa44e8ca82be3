#version 450
#extension GL_GOOGLE_include_directive : require
// Census L_c forward + per-workgroup partial sums (SPEC §5). For pixel p of sample n:
//   grey = 255 (0.2989 R + 0.5870 G + 0.1140 B), zero outside the image;
//   t_o = d_o / sqrt(0.81 + d_o^2), d_o = grey(p + o) - grey(p), o in the 7x7 window;
//   dist = sum_o (t_o - t~_o)^2 / (0.1 + (t_o - t~_o)^2), e = psi(dist)
//   w = wa'(p) * wb(p) * border(p), border = 0 within 3 pixels of the image border.
// Sums w*e and w per workgroup and direction (as loss_psi_forward.comp) and saves, for the
// backward gather, S(n, 0) = w * psi'(dist) (2N x 1 x H x W).
// d_o is computed from the RGB differences, 255 k . (RGB(p + o) - RGB(p)): subtracting nearby
// floats is exact, so d keeps float32 relative precision even where d is small (a difference
// of two rounded greys near 128 would carry ~1e-5 absolute error, which the steep soft
// Hamming derivative turns into ~1e-4 relative gradient error).
#include "common.glsl"
#include "loss_common.glsl"
layout(local_size_x = 64) in;
// Inputs as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
TEXELS(0, A)
TEXELS(1, B)
TEXELS(2, WA)
TEXELS(3, WB)
TENSOR_BUFFER_WO(4, P)
TENSOR_BUFFER_WO(5, S)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint wa_off, wa_ns, wb_off, wb_ns, p_off;
  uint s_off, s_ns;
  uint half_n, h, w, groups, per_inv, flags;
} pc;
shared vec2 red[64];

const vec3 kGrey = vec3(255.0 * 0.2989, 255.0 * 0.5870, 255.0 * 0.1140);
// Only pixels with w != 0 evaluate the window, and those are >= 3 pixels from every edge
// (the border mask), so the 7x7 taps need no bounds check: zero padding never applies to
// a weighted pixel.
vec3 rgb_a(uint o) {
  return vec3(FETCH1(A, o), FETCH1(A, o + pc.a_cs),
              FETCH1(A, o + 2u * pc.a_cs));
}
vec3 rgb_b(uint o) {
  return vec3(FETCH1(B, o), FETCH1(B, o + pc.b_cs),
              FETCH1(B, o + 2u * pc.b_cs));
}

void main() {
  uint l = gl_LocalInvocationID.x, g = gl_WorkGroupID.x, dir = gl_WorkGroupID.y;
  uint hw = pc.h * pc.w;
  uint total = pc.half_n * hw;
  vec2 s = vec2(0.0);
  for (uint k = 0u; k < pc.per_inv; ++k) {
    uint i = (g * pc.per_inv + k) * 64u + l;
    if (i >= total) break;
    uint n = dir * pc.half_n + i / hw, p = i % hw;
    int x = int(p % pc.w), y = int(p / pc.w);
    float w = (x >= 3 && y >= 3 && x + 3 < int(pc.w) && y + 3 < int(pc.h)) ? 1.0 : 0.0;
    if ((pc.flags & LOSS_HAS_WA) != 0u) {
      float m = FETCH1(WA, pc.wa_off + n * pc.wa_ns + p);
      w *= (pc.flags & LOSS_COMPLEMENT_WA) != 0u ? 1.0 - m : m;
    }
    if ((pc.flags & LOSS_HAS_WB) != 0u) w *= FETCH1(WB, pc.wb_off + n * pc.wb_ns + p);
    float coeff = 0.0;
    if (w != 0.0) {
      uint ia = pc.a_off + n * pc.a_ns + p, ib = pc.b_off + n * pc.b_ns + p;
      vec3 ca = rgb_a(ia), cb = rgb_b(ib);
      float dist = 0.0;
      for (int oy = -3; oy <= 3; ++oy)
        for (int ox = -3; ox <= 3; ++ox) {
          int d = oy * int(pc.w) + ox;
          float da = dot(kGrey, rgb_a(uint(int(ia) + d)) - ca);
          float db = dot(kGrey, rgb_b(uint(int(ib) + d)) - cb);
          float t = da * inversesqrt(0.81 + da * da) - db * inversesqrt(0.81 + db * db);
          dist += t * t / (0.1 + t * t);
        }
      s += vec2(w * loss_psi(dist), w);
      coeff = w * loss_psi_grad(dist);
    }
    S[pc.s_off + n * pc.s_ns + p] = coeff;
  }
  red[l] = s;
  barrier();
  for (uint h = 32u; h > 0u; h >>= 1) {
    if (l < h) red[l] += red[l + h];
    barrier();
  }
  if (l == 0u) {
    uint o = pc.p_off + (dir * pc.groups + g) * 2u;
    P[o] = red[0].x;
    P[o + 1u] = red[0].y;
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// Masked psi-mean, forward + per-workgroup partial sums (photometric L_p and the inpainting
// level term of L_a). Per pixel p of sample n:
//   e(p) = (1/C) sum_c psi(A(n,c,p) - B(n,c,p)),  w(p) = wa'(p) * wb(p)
// with wa' = wa or 1 - wa (flag), absent masks = 1. Workgroup (g, dir) sums w*e and w over
// its per_inv * 64 pixels of direction dir (samples dir*N .. dir*N + N - 1) into
// P[(dir * groups + g) * 2 + {0, 1}]; loss_finalize.comp adds the partials.
#include "common.glsl"
#include "loss_common.glsl"
layout(local_size_x = 64) in;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, A)
TEXELS(1, B)
TEXELS(2, WA)
TEXELS(3, WB)
TENSOR_BUFFER_WO(4, P)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint wa_off, wa_ns, wb_off, wb_ns, p_off;
  uint half_n, c, hw, groups, per_inv, flags;
} pc;
shared vec2 red[64];
void main() {
  uint l = gl_LocalInvocationID.x, g = gl_WorkGroupID.x, dir = gl_WorkGroupID.y;
  uint total = pc.half_n * pc.hw;
  float inv_c = 1.0 / float(pc.c);
  vec2 s = vec2(0.0);
  for (uint k = 0u; k < pc.per_inv; ++k) {
    uint i = (g * pc.per_inv + k) * 64u + l;
    if (i >= total) break;
    uint n = dir * pc.half_n + i / pc.hw, p = i % pc.hw;
    float w = 1.0;
    if ((pc.flags & LOSS_HAS_WA) != 0u) {
      float m = FETCH1(WA, pc.wa_off + n * pc.wa_ns + p);
      w = (pc.flags & LOSS_COMPLEMENT_WA) != 0u ? 1.0 - m : m;
    }
    if ((pc.flags & LOSS_HAS_WB) != 0u) w *= FETCH1(WB, pc.wb_off + n * pc.wb_ns + p);
    float e = 0.0;
    for (uint c = 0u; c < pc.c; ++c)
      e += loss_psi(FETCH1(A, pc.a_off + n * pc.a_ns + c * pc.a_cs + p) -
                    FETCH1(B, pc.b_off + n * pc.b_ns + c * pc.b_cs + p));
    s += vec2(w * (e * inv_c), w);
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

#version 450
#extension GL_GOOGLE_include_directive : require
// Smoothness L_s forward + per-workgroup partial sums: over the elements (n, c, p) of
// direction dir (samples dir*N .. dir*N + N - 1, both channels), sums |F(x+1) - F(x)|
// (x < W-1) and |F(y+1) - F(y)| (y < H-1) into P[(dir * groups + g) * 2 + {0, 1}].
// With edge > 0 (not SPEC) each difference is weighted by exp(-edge * mean_c |dI|), the
// same difference of the image I (3 channels) of sample n; edge = 0 never reads I.
// loss_finalize.comp (mode 1) divides by the element counts N*2*H*(W-1) and N*2*(H-1)*W.
#include "common.glsl"
#include "loss_common.glsl"
layout(local_size_x = 64) in;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, F)
TENSOR_BUFFER_WO(1, P)
TEXELS(2, I)
layout(push_constant) uniform PC {
  uint f_off, f_cs, f_ns, p_off;
  uint half_n, c, h, w, groups, per_inv;
  uint i_off, i_cs, i_ns;
  float edge;
} pc;
shared vec2 red[64];
// exp(-edge * mean_c |I(q) - I(p)|) of sample n, image offsets p and q within a channel;
// exactly 1 (so the products are SPEC's unweighted terms) without reading I when edge = 0.
float edge_weight(uint n, uint p, uint q) {
  if (pc.edge == 0.0) return 1.0;
  uint b = pc.i_off + n * pc.i_ns;
  float d = 0.0;
  for (uint k = 0u; k < 3u; ++k)
    d += abs(FETCH1(I, b + k * pc.i_cs + q) - FETCH1(I, b + k * pc.i_cs + p));
  return exp(-pc.edge * (d / 3.0));
}
void main() {
  uint l = gl_LocalInvocationID.x, g = gl_WorkGroupID.x, dir = gl_WorkGroupID.y;
  uint hw = pc.h * pc.w, per_n = pc.c * hw;
  uint total = pc.half_n * per_n;
  vec2 s = vec2(0.0);
  for (uint k = 0u; k < pc.per_inv; ++k) {
    uint i = (g * pc.per_inv + k) * 64u + l;
    if (i >= total) break;
    uint nl = i / per_n, r = i - nl * per_n, c = r / hw, p = r - c * hw;
    uint x = p % pc.w, y = p / pc.w;
    uint n = dir * pc.half_n + nl;
    uint o = pc.f_off + n * pc.f_ns + c * pc.f_cs + p;
    float v = FETCH1(F, o);
    if (x + 1u < pc.w) s.x += edge_weight(n, p, p + 1u) * abs(FETCH1(F, o + 1u) - v);
    if (y + 1u < pc.h) s.y += edge_weight(n, p, p + pc.w) * abs(FETCH1(F, o + pc.w) - v);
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

#version 450
#extension GL_GOOGLE_include_directive : require
// Census L_c backward as a gather (deterministic, no atomics), one invocation per pixel q.
// With the saved coefficient c = w psi'(dist) (loss_census_forward.comp), f(u) = u^2 / (0.1 +
// u^2), f'(u) = 0.2 u / (0.1 + u^2)^2, t(d) = d / sqrt(0.81 + d^2), t'(d) = 0.81 / (0.81 +
// d^2)^1.5: grey(q) enters its own window (d_o'(q) = g(q + o') - g(q), derivative -1) and the
// window of every p = q - o (d_o(p) = g(q) - g(p), derivative +1). The pair (q, p = q - o)
// appears in both: as q's offset o' = -o and as p's offset o, with d_{-o}(q) = -d_o(p) and
// t, f' odd, t' even, so both terms share one evaluation of U = u_o(p) = t(DA) - t(DB),
// DA = gA(q) - gA(p), DB likewise:
//   dL/dgA(q) = s sum_o (c(q) + c(q - o)) f'(U) t'(DA)
//   dL/dgB(q) = -s sum_o (c(q) + c(q - o)) f'(U) t'(DB)
// with s = gL / norm[dir] and zero padding (c = 0 and RGB = 0 outside); then
// dL/dRGB = 255 (0.2989, 0.5870, 0.1140) dL/dgrey. o = 0 gives U = 0, f'(0) = 0. The d are
// recomputed from RGB differences exactly as in the forward.
// Flags: bit0 write GA, bit1 write GB, bit2/3 accumulate into GA/GB.
#include "common.glsl"
layout(local_size_x = 64) in;
// The 49-tap reads as R32F uniform texel buffers (a vector gather on lavapipe, not a
// per-lane loop with bounds checks).
TEXELS(0, A)
TEXELS(1, B)
TEXELS(2, S)
TENSOR_BUFFER_RO(3, NORM)
TENSOR_BUFFER_RO(4, GLOSS)
TENSOR_BUFFER(5, GA)
TENSOR_BUFFER(6, GB)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint s_off, s_ns, norm_off, gloss_off;
  uint ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint half_n, h, w, flags;
} pc;

const vec3 kGrey = vec3(255.0 * 0.2989, 255.0 * 0.5870, 255.0 * 0.1140);
vec3 rgb_a_at(uint o) {
  return vec3(FETCH1(A, o), FETCH1(A, o + pc.a_cs),
              FETCH1(A, o + 2u * pc.a_cs));
}
vec3 rgb_b_at(uint o) {
  return vec3(FETCH1(B, o), FETCH1(B, o + pc.b_cs),
              FETCH1(B, o + 2u * pc.b_cs));
}
float fprime(float u) {
  float q = 0.1 + u * u;
  return 0.2 * u / (q * q);
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w;
  if (i >= 2u * pc.half_n * hw) return;
  uint n = i / hw, p = i - n * hw;
  int x = int(p % pc.w), y = int(p / pc.w);
  uint dir = n / pc.half_n;
  float cq = FETCH1(S, pc.s_off + n * pc.s_ns + p);
  vec3 aq = rgb_a_at(pc.a_off + n * pc.a_ns + p), bq = rgb_b_at(pc.b_off + n * pc.b_ns + p);
  float acc_a = 0.0, acc_b = 0.0;
  // One branch-free loop: a tap outside the image reads the centre (a safe address) and
  // is replaced by zero (zero padding: RGB = 0, c = 0).
  uint ia = pc.a_off + n * pc.a_ns + p, ib = pc.b_off + n * pc.b_ns + p;
  uint is = pc.s_off + n * pc.s_ns + p;
  for (int oy = -3; oy <= 3; ++oy)
    for (int ox = -3; ox <= 3; ++ox) {
      bool inside = uint(x - ox) < pc.w && uint(y - oy) < pc.h;
      int d = inside ? oy * int(pc.w) + ox : 0;
      float cp = FETCH1(S, int(is) - d);
      vec3 pa = rgb_a_at(uint(int(ia) - d)), pb = rgb_b_at(uint(int(ib) - d));
      float k = cq + (inside ? cp : 0.0);
      float da = dot(kGrey, aq - (inside ? pa : vec3(0.0)));
      float db = dot(kGrey, bq - (inside ? pb : vec3(0.0)));
      float ra = inversesqrt(0.81 + da * da), rb = inversesqrt(0.81 + db * db);
      float kf = k * fprime(da * ra - db * rb);
      acc_a += kf * (0.81 * ra * ra * ra);
      acc_b -= kf * (0.81 * rb * rb * rb);
    }
  float s = GLOSS[pc.gloss_off] / NORM[pc.norm_off + dir];
  if ((pc.flags & 1u) != 0u) {
    uint o = pc.ga_off + n * pc.ga_ns + p;
    for (uint c = 0u; c < 3u; ++c) {
      float gv = s * kGrey[c] * acc_a;
      GA[o + c * pc.ga_cs] = (pc.flags & 4u) != 0u ? GA[o + c * pc.ga_cs] + gv : gv;
    }
  }
  if ((pc.flags & 2u) != 0u) {
    uint o = pc.gb_off + n * pc.gb_ns + p;
    for (uint c = 0u; c < 3u; ++c) {
      float gv = s * kGrey[c] * acc_b;
      GB[o + c * pc.gb_cs] = (pc.flags & 8u) != 0u ? GB[o + c * pc.gb_cs] + gv : gv;
    }
  }
}

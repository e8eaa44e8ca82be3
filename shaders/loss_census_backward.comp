#version 450
#extension GL_GOOGLE_include_directive : require
// Census L_c backward as a gather (deterministic, no atomics), one invocation per pixel q.
// With the saved coefficient c = w psi'(dist) (loss_census_forward.comp), f(u) = u^2 / (0.1 +
// u^2), f'(u) = 0.2 u / (0.1 + u^2)^2, t(d) = d / sqrt(0.81 + d^2), t'(d) = 0.81 / (0.81 +
// d^2)^1.5 and u = t(dA) - t(dB): grey(q) enters its own window (d_o(q) = g(q + o) - g(q),
// derivative -1) and the window of every p = q - o (d_o(p) = g(q) - g(p), derivative +1):
//   dL/dgB(q) = s sum_{o != 0} [ c(q) f'(u_o(q)) t'(dB_o(q)) - c(q-o) f'(u_o(q-o)) t'(dB_o(q-o)) ]
//   dL/dgA(q) = -(the same with t'(dA) in place of t'(dB))
// with s = gL / norm[dir]; then dL/dRGB = 255 (0.2989, 0.5870, 0.1140) dL/dgrey. The d_o are
// recomputed from RGB differences exactly as in the forward.
// Flags: bit0 write GA, bit1 write GB, bit2/3 accumulate into GA/GB.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, A)
TENSOR_BUFFER_RO(1, B)
TENSOR_BUFFER_RO(2, S)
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
bool outside(int x, int y) { return x < 0 || y < 0 || x >= int(pc.w) || y >= int(pc.h); }
vec3 rgb_a(uint n, int x, int y) {  // zero outside the image
  if (outside(x, y)) return vec3(0.0);
  uint o = pc.a_off + n * pc.a_ns + uint(y) * pc.w + uint(x);
  return vec3(A[o], A[o + pc.a_cs], A[o + 2u * pc.a_cs]);
}
vec3 rgb_b(uint n, int x, int y) {
  if (outside(x, y)) return vec3(0.0);
  uint o = pc.b_off + n * pc.b_ns + uint(y) * pc.w + uint(x);
  return vec3(B[o], B[o + pc.b_cs], B[o + 2u * pc.b_cs]);
}
float coeff(uint n, int x, int y) {
  return outside(x, y) ? 0.0 : S[pc.s_off + n * pc.s_ns + uint(y) * pc.w + uint(x)];
}
float fprime(float u) {
  float q = 0.1 + u * u;
  return 0.2 * u / (q * q);
}
float tprime(float d) {
  float q = 0.81 + d * d;
  return 0.81 / (q * sqrt(q));
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w;
  if (i >= 2u * pc.half_n * hw) return;
  uint n = i / hw, p = i - n * hw;
  int x = int(p % pc.w), y = int(p / pc.w);
  uint dir = n / pc.half_n;
  float cq = coeff(n, x, y);
  vec3 aq = rgb_a(n, x, y), bq = rgb_b(n, x, y);
  float acc_a = 0.0, acc_b = 0.0;
  for (int oy = -3; oy <= 3; ++oy)
    for (int ox = -3; ox <= 3; ++ox) {
      if (ox == 0 && oy == 0) continue;
      if (cq != 0.0) {  // q's own window: r = q + o
        float da = dot(kGrey, rgb_a(n, x + ox, y + oy) - aq);
        float db = dot(kGrey, rgb_b(n, x + ox, y + oy) - bq);
        float k = cq * fprime(da / sqrt(0.81 + da * da) - db / sqrt(0.81 + db * db));
        acc_a -= k * tprime(da);
        acc_b += k * tprime(db);
      }
      float cp = coeff(n, x - ox, y - oy);
      if (cp != 0.0) {  // the window of p = q - o, where q is p's neighbour o (p is inside)
        float da = dot(kGrey, aq - rgb_a(n, x - ox, y - oy));
        float db = dot(kGrey, bq - rgb_b(n, x - ox, y - oy));
        float k = cp * fprime(da / sqrt(0.81 + da * da) - db / sqrt(0.81 + db * db));
        acc_a += k * tprime(da);
        acc_b -= k * tprime(db);
      }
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

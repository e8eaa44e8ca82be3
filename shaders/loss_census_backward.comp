#version 450
#extension GL_GOOGLE_include_directive : require
// Census L_c backward as a gather (deterministic, no atomics), one invocation per pixel q.
// From the saved S (coefficient c = w psi'(dist), grey of A, grey of B; see
// loss_census_forward.comp), with f(u) = u^2 / (0.1 + u^2), f'(u) = 0.2 u / (0.1 + u^2)^2,
// t(d) = d / sqrt(0.81 + d^2), t'(d) = 0.81 / (0.81 + d^2)^1.5 and u = t(dA) - t(dB):
// grey(q) enters its own window (d_o(q) = g(q + o) - g(q), derivative -1) and the window of
// every p = q - o (d_o(p) = g(q) - g(p), derivative +1), so
//   dL/dgB(q) = s sum_{o != 0} [ c(q) f'(u_o(q)) t'(dB_o(q)) - c(q-o) f'(u_o(q-o)) t'(dB_o(q-o)) ]
//   dL/dgA(q) = -(the same with t'(dA) in place of t'(dB))
// with s = gL / norm[dir]; then dL/dRGB = 255 (0.2989, 0.5870, 0.1140) dL/dgrey.
// Flags: bit0 write GA, bit1 write GB, bit2/3 accumulate into GA/GB.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, S)
TENSOR_BUFFER_RO(1, NORM)
TENSOR_BUFFER_RO(2, GLOSS)
TENSOR_BUFFER(3, GA)
TENSOR_BUFFER(4, GB)
layout(push_constant) uniform PC {
  uint s_off, s_cs, s_ns, norm_off, gloss_off;
  uint ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint half_n, h, w, flags;
} pc;

// Channel ch of S at (x, y) of sample n, zero outside.
float sv(uint n, uint ch, int x, int y) {
  if (x < 0 || y < 0 || x >= int(pc.w) || y >= int(pc.h)) return 0.0;
  return S[pc.s_off + n * pc.s_ns + ch * pc.s_cs + uint(y) * pc.w + uint(x)];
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
  float cq = sv(n, 0u, x, y), gaq = sv(n, 1u, x, y), gbq = sv(n, 2u, x, y);
  float acc_a = 0.0, acc_b = 0.0;
  for (int oy = -3; oy <= 3; ++oy)
    for (int ox = -3; ox <= 3; ++ox) {
      if (ox == 0 && oy == 0) continue;
      if (cq != 0.0) {  // q's own window: r = q + o
        float da = sv(n, 1u, x + ox, y + oy) - gaq, db = sv(n, 2u, x + ox, y + oy) - gbq;
        float ta = da / sqrt(0.81 + da * da), tb = db / sqrt(0.81 + db * db);
        float k = cq * fprime(ta - tb);
        acc_a -= k * tprime(da);
        acc_b += k * tprime(db);
      }
      float cp = sv(n, 0u, x - ox, y - oy);
      if (cp != 0.0) {  // the window of p = q - o, where q is p's neighbour o
        float da = gaq - sv(n, 1u, x - ox, y - oy), db = gbq - sv(n, 2u, x - ox, y - oy);
        float ta = da / sqrt(0.81 + da * da), tb = db / sqrt(0.81 + db * db);
        float k = cp * fprime(ta - tb);
        acc_a += k * tprime(da);
        acc_b -= k * tprime(db);
      }
    }
  float s = 255.0 * GLOSS[pc.gloss_off] / NORM[pc.norm_off + dir];
  const vec3 kc = vec3(0.2989, 0.5870, 0.1140);
  if ((pc.flags & 1u) != 0u) {
    uint o = pc.ga_off + n * pc.ga_ns + p;
    for (uint c = 0u; c < 3u; ++c) {
      float gv = s * kc[c] * acc_a;
      GA[o + c * pc.ga_cs] = (pc.flags & 4u) != 0u ? GA[o + c * pc.ga_cs] + gv : gv;
    }
  }
  if ((pc.flags & 2u) != 0u) {
    uint o = pc.gb_off + n * pc.gb_ns + p;
    for (uint c = 0u; c < 3u; ++c) {
      float gv = s * kc[c] * acc_b;
      GB[o + c * pc.gb_cs] = (pc.flags & 8u) != 0u ? GB[o + c * pc.gb_cs] + gv : gv;
    }
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// Occlusion masks (SPEC §3), no gradient. F is 2N x 2 x H x W (forward flows, then backward
// flows); sample n's partner is n + N (n < N) or n - N. Per pixel p of sample n:
//   q = p + V(p), Vp~ = S(V_partner, q) (bilinear, zero padding, x0 = floor(qx))
//   M = |V + Vp~| > alpha1 (|V| + |Vp~|) + alpha2   (Euclidean norms)
//   MO = M if 0 <= qx <= W-1 and 0 <= qy <= H-1 (closed interval), else 0
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, F)
TENSOR_BUFFER_WO(1, M)
TENSOR_BUFFER_WO(2, MO)
layout(push_constant) uniform PC {
  uint f_off, f_cs, f_ns, m_off, m_ns, mo_off, mo_ns;
  uint half_n, h, w;
  float alpha1, alpha2;
} pc;

float tap(uint n, uint c, int x, int y) {
  if (x < 0 || y < 0 || x >= int(pc.w) || y >= int(pc.h)) return 0.0;
  return F[pc.f_off + n * pc.f_ns + c * pc.f_cs + uint(y) * pc.w + uint(x)];
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w;
  if (i >= 2u * pc.half_n * hw) return;
  uint n = i / hw, p = i - n * hw;
  uint x = p % pc.w, y = p / pc.w;
  uint partner = n < pc.half_n ? n + pc.half_n : n - pc.half_n;
  uint base = pc.f_off + n * pc.f_ns + p;
  float u = F[base], v = F[base + pc.f_cs];
  float qx = float(x) + u, qy = float(y) + v;
  float bu = 0.0, bv = 0.0;
  // Positions beyond one pixel outside the frame touch no tap (also guards the int cast).
  if (qx > -1.0 && qy > -1.0 && qx < float(pc.w) && qy < float(pc.h)) {
    float fx0 = floor(qx), fy0 = floor(qy);
    float fx = qx - fx0, fy = qy - fy0;
    int x0 = int(fx0), y0 = int(fy0);
    float w00 = (1.0 - fx) * (1.0 - fy), w10 = fx * (1.0 - fy);
    float w01 = (1.0 - fx) * fy, w11 = fx * fy;
    bu = w00 * tap(partner, 0u, x0, y0) + w10 * tap(partner, 0u, x0 + 1, y0) +
         w01 * tap(partner, 0u, x0, y0 + 1) + w11 * tap(partner, 0u, x0 + 1, y0 + 1);
    bv = w00 * tap(partner, 1u, x0, y0) + w10 * tap(partner, 1u, x0 + 1, y0) +
         w01 * tap(partner, 1u, x0, y0 + 1) + w11 * tap(partner, 1u, x0 + 1, y0 + 1);
  }
  float su = u + bu, sv = v + bv;
  float lhs = sqrt(su * su + sv * sv);
  float rhs = pc.alpha1 * (sqrt(u * u + v * v) + sqrt(bu * bu + bv * bv)) + pc.alpha2;
  float occ = lhs > rhs ? 1.0 : 0.0;
  bool inside = qx >= 0.0 && qx <= float(pc.w - 1u) && qy >= 0.0 && qy <= float(pc.h - 1u);
  M[pc.m_off + n * pc.m_ns + p] = occ;
  MO[pc.mo_off + n * pc.mo_ns + p] = inside ? occ : 0.0;
}

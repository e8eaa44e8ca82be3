#version 450
#extension GL_GOOGLE_include_directive : require
// Middlebury flow colour coding (Baker et al. 2011; SPEC §8): rgb (N,3,H,W) in 0..255 of a
// flow (N,2,H,W) normalised by max_flow, with an optional validity mask (N,1,H,W; > 0.5 =
// valid). Invalid pixels (mask, NaN, |u| or |v| > 1e9) are black.
//
// Byte-exact by construction: after the two correctly rounded products u * inv_max and
// v * inv_max, everything is integer arithmetic (a 28-step CORDIC gives the angle and the
// magnitude, the wheel blend and the saturation are fixed point), so this shader and the
// CPU reference (reference/flow_color_ref.cpp, the same steps in C++) agree to the byte on
// every device. The fixed point approximates the classic double-precision formula
// atan2(-v, -u) / pi, col = 1 - rad (1 - col) or 0.75 col, round(255 col) within one level.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, F)
TENSOR_BUFFER_RO(1, M)
TENSOR_BUFFER_WO(2, Y)
layout(push_constant) uniform PC {
  uint f_off, f_cs, f_ns;
  uint m_off, m_ns;
  uint y_off, y_cs, y_ns;
  uint n, hw, has_mask;
  float inv_max;
} pc;

// The 55 colours: RY 15, YG 6, GC 4, CB 11, BM 13, MR 6, entries floor(255 i / segment).
const uint WHEEL[55] = uint[](
    0xFF0000u, 0xFF1100u, 0xFF2200u, 0xFF3300u, 0xFF4400u, 0xFF5500u, 0xFF6600u, 0xFF7700u,
    0xFF8800u, 0xFF9900u, 0xFFAA00u, 0xFFBB00u, 0xFFCC00u, 0xFFDD00u, 0xFFEE00u,
    0xFFFF00u, 0xD5FF00u, 0xAAFF00u, 0x80FF00u, 0x55FF00u, 0x2BFF00u,
    0x00FF00u, 0x00FF3Fu, 0x00FF7Fu, 0x00FFBFu,
    0x00FFFFu, 0x00E8FFu, 0x00D1FFu, 0x00BAFFu, 0x00A3FFu, 0x008CFFu, 0x0074FFu, 0x005DFFu,
    0x0046FFu, 0x002FFFu, 0x0018FFu,
    0x0000FFu, 0x1300FFu, 0x2700FFu, 0x3A00FFu, 0x4E00FFu, 0x6200FFu, 0x7500FFu, 0x8900FFu,
    0x9C00FFu, 0xB000FFu, 0xC400FFu, 0xD700FFu, 0xEB00FFu,
    0xFF00FFu, 0xFF00D5u, 0xFF00AAu, 0xFF0080u, 0xFF0055u, 0xFF002Bu);
// round(atan(2^-i) / pi * 2^30): angles in units of pi * 2^-30.
const int ATAN_T[28] = int[](268435456, 158466703, 83729454, 42502378, 21333666, 10677233,
    5339919, 2670123, 1335082, 667543, 333772, 166886, 83443, 41722, 20861, 10430, 5215, 2608,
    1304, 652, 326, 163, 81, 41, 20, 10, 5, 3);
const uint INV_K15 = 19898u;  // round(2^15 / K), K = the CORDIC gain of 28 steps
const int HALF_TURN = 1 << 30;  // pi
const int QUARTER_TURN = 1 << 29;

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= pc.n * pc.hw) return;
  uint n = i / pc.hw, p = i - n * pc.hw;
  float u = F[pc.f_off + n * pc.f_ns + p];
  float v = F[pc.f_off + n * pc.f_ns + pc.f_cs + p];
  bool ok = !isnan(u) && !isnan(v) && abs(u) <= 1e9 && abs(v) <= 1e9;
  if (pc.has_mask != 0u) ok = ok && M[pc.m_off + n * pc.m_ns + p] > 0.5;
  uvec3 rgb = uvec3(0u);
  if (ok) {
    precise float nu = u * pc.inv_max;
    precise float nv = v * pc.inv_max;
    // Tiny values to 0 (denormals may be flushed on one device and not on another).
    if (abs(nu) < 5.421010862e-20) nu = 0.0;  // 2^-64
    if (abs(nv) < 5.421010862e-20) nv = 0.0;
    float m = max(abs(nu), abs(nv));
    bool big = m > 2.0;  // then |V| / max_flow > 1 for sure: only the angle matters
    float scale = 134217728.0;  // 2^27: |X|, |Y| <= 2^28
    if (big) {
      int e = (floatBitsToInt(m) >> 23) - 127;
      scale = intBitsToFloat((127 + 26 - e) << 23);  // m * scale in [2^26, 2^27)
    }
    // The vector (-u, -v) of the classic atan2(-v, -u), exact power-of-two scaling.
    precise float sx = -nu * scale;
    precise float sy = -nv * scale;
    int X = int(sx), Y = int(sy);
    int zlo = -QUARTER_TURN, zhi = QUARTER_TURN, off = 0;
    if (X < 0) {  // rotate by pi into the right half plane
      X = -X;
      if (Y <= 0) {  // (-u, -v) in the lower left (v = 0 included: atan2(-0, -u) = -pi)
        off = -HALF_TURN;
        zlo = 0;
      } else {
        off = HALF_TURN;
        zhi = 0;
      }
      Y = -Y;
    }
    int z = 0;
    for (int k = 0; k < 28; ++k) {
      // Branch-free: s = +1 rotates clockwise (y > 0), -1 counter-clockwise.
      int s = Y > 0 ? 1 : -1, dx = Y >> k, dy = X >> k;
      X += s * dx;
      Y -= s * dy;
      z += s * ATAN_T[k];
    }
    int a = off + clamp(z, zlo, zhi);           // atan2(-v, -u) / pi * 2^30, in [-2^30, 2^30]
    uint fk = (uint(a + HALF_TURN) >> 6) * 27u;  // (a + 1) / 2 * 54, units 2^-24
    uint k0 = fk >> 24, k1 = (k0 + 1u) % 55u, f16 = (fk >> 8) & 0xFFFFu;
    uint r16 = big ? 0xFFFFFFFFu : ((uint(X) >> 12) * INV_K15) >> 14;  // |V| / max_flow * 2^16
    bool dim = r16 > 65536u;
    uint c0 = WHEEL[k0], c1 = WHEEL[k1];
    for (int b = 0; b < 3; ++b) {
      uint sh = uint(16 - 8 * b);
      uint C = ((c0 >> sh) & 255u) * (65536u - f16) + ((c1 >> sh) & 255u) * f16;  // 255 col 2^16
      uint B16 = dim ? (C * 3u) >> 2 : 16711680u - ((r16 * ((16711680u - C) >> 8)) >> 8);
      rgb[b] = (B16 + 32768u) >> 16;
    }
  }
  uint yi = pc.y_off + n * pc.y_ns + p;
  Y[yi] = float(rgb.r);
  Y[yi + pc.y_cs] = float(rgb.g);
  Y[yi + 2u * pc.y_cs] = float(rgb.b);
}

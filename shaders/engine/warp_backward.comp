#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of the (boundary dilated) warp y(n, c, p) = S(X_n,c, q), q = p0_n + p + V_n(p).
// One invocation: one output pixel p, a loop over all C channels (C iterations).
//  - WANT_DV: dV(n, :, p) (+)= sum_c g(n, c, p) * dS/dq, with
//      dS/dqx = (1 - fy)(X10 - X00) + fy (X11 - X01),
//      dS/dqy = (1 - fx)(X01 - X00) + fx (X11 - X10),
//    so at an integer position (fx = 0) the derivative is the forward difference (SPEC §1).
//  - WANT_DX: scatters g * w_k into the 4 neighbours of q in the exact 64-bit fixed-point
//    accumulator ACC (warp_common.glsl), scaled per (n, c) plane by 2^e from the plane's
//    max |g| that warp_grad_absmax.comp left in ACC[acc_off + n * C + c]. Zero weights and
//    out-of-range neighbours are skipped. warp_grad_resolve.comp turns ACC into dX.
#include "common.glsl"
#include "warp_common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int HAS_P0 = 0;
layout(constant_id = 1) const int WANT_DV = 1;
layout(constant_id = 2) const int WANT_DX = 1;
// Inputs as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
TEXELS(0, G)
TEXELS(1, X)
TEXELS(2, V)
TEXELS(3, P0)
TENSOR_BUFFER(4, DV)
layout(std430, set = 0, binding = 5) buffer acc_buf { uint ACC[]; };
layout(push_constant) uniform PC {
  uint g_off, g_cs, g_ns, x_off, x_cs, x_ns, v_off, v_cs, v_ns, p_off;
  uint dv_off, dv_cs, dv_ns, acc_off;
  uint n, c, h, w, xh, xw;
  int log2_hw;
  uint acc_dv;
} pc;

void main() {
  const uint p = gl_GlobalInvocationID.x;
  const uint n = gl_GlobalInvocationID.z;
  if (p >= pc.h * pc.w) return;
  const int py = int(p / pc.w), px = int(p - uint(py) * pc.w);
  const uint vi = pc.v_off + n * pc.v_ns + p;
  const float u = FETCH1(V, vi), v = FETCH1(V, vi + pc.v_cs);
  float ox = 0.0, oy = 0.0;
  if (HAS_P0 != 0) {
    ox = FETCH1(P0, pc.p_off + 2u * n);
    oy = FETCH1(P0, pc.p_off + 2u * n + 1u);
  }
  int x0, y0;
  float fx, fy;
  warp_split(ox, px, u, x0, fx);
  warp_split(oy, py, v, y0, fy);
  const int XW = int(pc.xw), XH = int(pc.xh);
  const bool okx0 = x0 >= 0 && x0 < XW, okx1 = x0 + 1 >= 0 && x0 + 1 < XW;
  const bool oky0 = y0 >= 0 && y0 < XH, oky1 = y0 + 1 >= 0 && y0 + 1 < XH;
  const bool ok00 = oky0 && okx0, ok10 = oky0 && okx1, ok01 = oky1 && okx0, ok11 = oky1 && okx1;
  const uint cx0 = uint(clamp(x0, 0, XW - 1)), cx1 = uint(clamp(x0 + 1, 0, XW - 1));
  const uint cy0 = uint(clamp(y0, 0, XH - 1)), cy1 = uint(clamp(y0 + 1, 0, XH - 1));
  const uint i00 = cy0 * pc.xw + cx0, i10 = cy0 * pc.xw + cx1;
  const uint i01 = cy1 * pc.xw + cx0, i11 = cy1 * pc.xw + cx1;
  const float w00 = (1.0 - fx) * (1.0 - fy), w10 = fx * (1.0 - fy);
  const float w01 = (1.0 - fx) * fy, w11 = fx * fy;
  // Scatter targets that can receive a non-zero weight.
  const bool s00 = ok00 && w00 != 0.0, s10 = ok10 && w10 != 0.0;
  const bool s01 = ok01 && w01 != 0.0, s11 = ok11 && w11 != 0.0;
  const bool any_target = s00 || s10 || s01 || s11;

  const uint xhw = pc.xh * pc.xw;
  const uint hdr = pc.acc_off + n * pc.c;                      // per-plane max words
  uint ab = pc.acc_off + pc.n * pc.c + 2u * (n * pc.c * xhw);  // this sample's data words
  uint gb = pc.g_off + n * pc.g_ns + p;
  uint xb = pc.x_off + n * pc.x_ns;
  float du = 0.0, dv = 0.0;
  for (uint c = 0; c < pc.c; ++c) {
    const float g = FETCH1(G, gb);
    if (WANT_DV != 0) {
      const float a = ok00 ? FETCH1(X, xb + i00) : 0.0;
      const float b = ok10 ? FETCH1(X, xb + i10) : 0.0;
      const float cc = ok01 ? FETCH1(X, xb + i01) : 0.0;
      const float d = ok11 ? FETCH1(X, xb + i11) : 0.0;
      du = fma(g, (1.0 - fy) * (b - a) + fy * (d - cc), du);
      dv = fma(g, (1.0 - fx) * (cc - a) + fx * (d - b), dv);
    }
    if (WANT_DX != 0 && any_target && g != 0.0) {
      const int e = warp_fixed_exponent(ACC[hdr + c], pc.log2_hw);
      const float gs = warp_scale(g, e);
      if (s00) WARP_FIXED_ADD(ACC, ab + 2u * i00, gs * w00)
      if (s10) WARP_FIXED_ADD(ACC, ab + 2u * i10, gs * w10)
      if (s01) WARP_FIXED_ADD(ACC, ab + 2u * i01, gs * w01)
      if (s11) WARP_FIXED_ADD(ACC, ab + 2u * i11, gs * w11)
    }
    gb += pc.g_cs;
    xb += pc.x_cs;
    ab += 2u * xhw;
  }
  if (WANT_DV != 0) {
    const uint o = pc.dv_off + n * pc.dv_ns + p;
    if (pc.acc_dv != 0u) {
      DV[o] += du;
      DV[o + pc.dv_cs] += dv;
    } else {
      DV[o] = du;
      DV[o + pc.dv_cs] = dv;
    }
  }
}

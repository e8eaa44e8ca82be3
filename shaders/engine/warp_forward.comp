#version 450
#extension GL_GOOGLE_include_directive : require
// Backward warp / boundary dilated warp, forward (SPEC §1, §4):
//   y(n, c, p) = S(X_n,c, p0_n + p + V_n(p)),  S bilinear with zero padding,
// p0_n = 0 for the plain warp (HAS_P0 = 0). X is N x C x XH x XW (the raw window for BDW,
// larger than the H x W output). With HAS_MASK, M(n, 0, p) = 1 where the sample position
// lies inside [0, XW-1] x [0, XH-1] (closed), else 0. One invocation: one output pixel and
// CB channels (gl_GlobalInvocationID.y = channel block); the position and the 4 weights are
// computed once per invocation. Loop work: CB iterations.
#include "common.glsl"
#include "warp_common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int HAS_P0 = 0;
layout(constant_id = 1) const int HAS_MASK = 0;
layout(constant_id = 2) const int CB = 8;
// Inputs as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
TEXELS(0, X)
TEXELS(1, V)
TEXELS(2, P0)  // N x 2 floats (x, y) when HAS_P0
TENSOR_BUFFER_WO(3, Y)
TENSOR_BUFFER_WO(4, M)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, v_off, v_cs, v_ns, p_off;
  uint y_off, y_cs, y_ns, m_off, m_ns;
  uint c, h, w, xh, xw;
} pc;

void main() {
  const uint p = gl_GlobalInvocationID.x;
  const uint cblock = gl_GlobalInvocationID.y;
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

  const uint c0 = cblock * uint(CB);
  uint xb = pc.x_off + n * pc.x_ns + c0 * pc.x_cs;
  uint yb = pc.y_off + n * pc.y_ns + c0 * pc.y_cs + p;
  for (int k = 0; k < CB; ++k) {
    if (c0 + uint(k) >= pc.c) break;
    const float a = ok00 ? FETCH1(X, xb + i00) : 0.0;
    const float b = ok10 ? FETCH1(X, xb + i10) : 0.0;
    const float c = ok01 ? FETCH1(X, xb + i01) : 0.0;
    const float d = ok11 ? FETCH1(X, xb + i11) : 0.0;
    Y[yb] = w00 * a + w10 * b + w01 * c + w11 * d;
    xb += pc.x_cs;
    yb += pc.y_cs;
  }
  if (HAS_MASK != 0 && cblock == 0u) {
    // Inside the closed interval: x0 in [0, XW-2], or x0 == XW-1 with fraction 0.
    const bool inx = x0 >= 0 && (x0 < XW - 1 || (x0 == XW - 1 && fx == 0.0));
    const bool iny = y0 >= 0 && (y0 < XH - 1 || (y0 == XH - 1 && fy == 0.0));
    M[pc.m_off + n * pc.m_ns + p] = inx && iny ? 1.0 : 0.0;
  }
}

#version 450
#extension GL_GOOGLE_include_directive : require
// Cost volume (SPEC §2.2 step 3): y(n, j, p) = (1/C) sum_c A(n, c, p) * B(n, c, p + d_j),
// d_j = (dx, dy), j = (dy + R)(2R + 1) + (dx + R), zero where p + d_j leaves the map; then
// LReLU when pc.lrelu. One invocation: PX consecutive pixels of one row times one
// displacement row dy (2R + 1 outputs each), a loop over C (register tiling: per channel
// PX loads of A and PX + 2R loads of B feed PX * (2R + 1) FMAs). Loop work per invocation
// is C iterations (C * (2R + 1) * PX unrolled), far below the 65,535 limit for any C < 60000.
#include "common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int R = 4;
layout(constant_id = 1) const int PX = 4;
const int D = 2 * R + 1;
const int SPAN = PX + 2 * R;
// Features as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
TEXELS(0, A)
TEXELS(1, B)
TENSOR_BUFFER_WO(2, Y)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns, y_off, y_cs, y_ns;
  uint c, h, w, lrelu;
  uint tiles_x;  // ceil(w / PX)
} pc;

void main() {
  const uint t = gl_GlobalInvocationID.x;
  const uint row = gl_GlobalInvocationID.y;  // dy + R
  const uint n = gl_GlobalInvocationID.z;
  if (t >= pc.h * pc.tiles_x) return;
  const int py = int(t / pc.tiles_x);
  const int px0 = int(t - uint(py) * pc.tiles_x) * PX;
  const int W = int(pc.w), H = int(pc.h);
  const int qy = py + int(row) - R;

  float acc[PX][D];
  for (int i = 0; i < PX; ++i)
    for (int k = 0; k < D; ++k) acc[i][k] = 0.0;

  if (qy >= 0 && qy < H) {
    // Column validity and clamped (always in-plane) indices of the B span and the A pixels.
    bool okb[SPAN];
    int xb[SPAN];
    for (int s = 0; s < SPAN; ++s) {
      int x = px0 - R + s;
      okb[s] = x >= 0 && x < W;
      xb[s] = clamp(x, 0, W - 1);
    }
    int xa[PX];
    for (int i = 0; i < PX; ++i) xa[i] = min(px0 + i, W - 1);
    uint ai = pc.a_off + n * pc.a_ns + uint(py) * pc.w;
    uint bi = pc.b_off + n * pc.b_ns + uint(qy) * pc.w;
    for (uint c = 0; c < pc.c; ++c) {
      float a[PX];
      for (int i = 0; i < PX; ++i) a[i] = FETCH1(A, ai + uint(xa[i]));
      float b[SPAN];
      for (int s = 0; s < SPAN; ++s) b[s] = okb[s] ? FETCH1(B, bi + uint(xb[s])) : 0.0;
      for (int i = 0; i < PX; ++i)
        for (int k = 0; k < D; ++k) acc[i][k] = fma(a[i], b[i + k], acc[i][k]);
      ai += pc.a_cs;
      bi += pc.b_cs;
    }
  }
  const float inv_c = 1.0 / float(pc.c);
  for (int i = 0; i < PX; ++i) {
    int px = px0 + i;
    if (px >= W) continue;
    uint yi = pc.y_off + n * pc.y_ns + (row * uint(D)) * pc.y_cs + uint(py) * pc.w + uint(px);
    for (int k = 0; k < D; ++k) {
      float v = acc[i][k] * inv_c;
      Y[yi + uint(k) * pc.y_cs] = pc.lrelu != 0u ? lrelu(v) : v;
    }
  }
}

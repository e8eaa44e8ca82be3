#version 450
#extension GL_GOOGLE_include_directive : require
// Backward of the cost volume to either feature map, as a gather (no scatter, no atomics):
//   target a: dA(c, p) = (1/C) sum_j g(j, p) B(c, p + d_j)
//   target b: dB(c, q) = (1/C) sum_j g(j, q - d_j) A(c, q - d_j)
// with g = dY (times LReLU'(y) = y > 0 ? 1 : 0.1 when pc.lrelu), and terms whose pixel
// p + d_j (resp. q - d_j) leaves the map dropped. One invocation: PX consecutive pixels of
// a row times CB channels of one target (a specialization constant; one dispatch each). Per
// displacement row it loads the PX x (2R+1) gradients once and then, per channel, one span
// of PX + 2R feature values. Loop work per invocation: (2R+1) * CB iterations (inner loops
// unrolled), far below the 65,535 limit. The invocations take (sample, channel block, tile)
// in one flat range (engine/ops/grid.h's folding), tiles fastest, so that a small map's few
// tiles still fill the workgroups (lavapipe runs a workgroup's idle lanes at full cost).
#include "common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int R = 4;
layout(constant_id = 1) const int PX = 4;
layout(constant_id = 2) const int CB = 4;
layout(constant_id = 3) const int TARGET = 0;  // 0: gradient by A, 1: by B
const int D = 2 * R + 1;
const int SPAN = PX + 2 * R;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop with bounds checks.
TEXELS(0, G)   // dY
TEXELS(1, Y)   // forward output (LReLU'), any if !lrelu
TEXELS(2, FA)
TEXELS(3, FB)
TENSOR_BUFFER(4, DA)
TENSOR_BUFFER(5, DB)
layout(push_constant) uniform PC {
  uint g_off, g_cs, g_ns, y_off, y_cs, y_ns;
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint da_off, da_cs, da_ns, db_off, db_cs, db_ns;
  uint c, h, w, lrelu, tiles_x;
  uint accumulate, cblocks;  // cblocks: channel blocks of CB (ceil(c / CB))
  uint n;  // samples
} pc;

void main() {
  const uint tiles = pc.h * pc.tiles_x, per_sample = tiles * pc.cblocks;
  const uint e = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 64u;
  const uint n = e / per_sample, r = e - n * per_sample;
  const uint cblock = r / tiles, t = r - cblock * tiles;
  if (n >= pc.n) return;
  const int W = int(pc.w), H = int(pc.h);
  const int py = int(t / pc.tiles_x);
  const int px0 = int(t - uint(py) * pc.tiles_x) * PX;
  const uint c0 = cblock * uint(CB);
  const bool is_a = TARGET == 0;  // a compile-time constant: every array index folds
  const int sgn = is_a ? 1 : -1;

  // The other feature map: B for target a, A for target b.
  const uint f_off = is_a ? pc.b_off : pc.a_off;
  const uint f_cs = is_a ? pc.b_cs : pc.a_cs;
  const uint f_ns = is_a ? pc.b_ns : pc.a_ns;

  float acc[PX][CB];
  for (int i = 0; i < PX; ++i)
    for (int cc = 0; cc < CB; ++cc) acc[i][cc] = 0.0;

  // Span columns px0 - R .. px0 + PX - 1 + R, clamped into the plane.
  bool oks[SPAN];
  int xs[SPAN];
  for (int s = 0; s < SPAN; ++s) {
    int x = px0 - R + s;
    oks[s] = x >= 0 && x < W;
    xs[s] = clamp(x, 0, W - 1);
  }

  for (int row = 0; row < D; ++row) {
    const int ry = py + sgn * (row - R);  // row of the neighbour pixel r = p +- d
    if (ry < 0 || ry >= H) continue;
    // g[i][k] for pixel i of the tile and displacement (row, k); zero where r leaves the map.
    // Target a: g at p = (py, px0 + i), r's column is span index i + k. Target b: g at
    // r = (ry, px0 + i - k + R), span index i - k + 2R. Indices and validity come from the
    // span tables, so after unrolling every array index is a constant.
    float g[PX][D];
    const uint grow = pc.g_off + n * pc.g_ns + uint(is_a ? py : ry) * pc.w;
    const uint yrow = pc.y_off + n * pc.y_ns + uint(is_a ? py : ry) * pc.w;
    for (int k = 0; k < D; ++k) {
      const uint j = uint(row * D + k);
      const uint gj = grow + j * pc.g_cs, yj = yrow + j * pc.y_cs;
      for (int i = 0; i < PX; ++i) {
        const int sp = is_a ? i + k : i - k + 2 * R;
        const uint col = is_a ? uint(xs[R + i]) : uint(xs[sp]);
        float gv = FETCH1(G, gj + col);
        if (pc.lrelu != 0u) gv *= lrelu_grad_from_output(FETCH1(Y, yj + col));
        g[i][k] = oks[sp] && oks[R + i] ? gv : 0.0;
      }
    }
    const uint fbase = f_off + n * f_ns + uint(ry) * pc.w;
    for (int cc = 0; cc < CB; ++cc) {
      // Channels past C (last block) recompute channel C-1; their sums are never stored.
      // (No early break: loops that index register arrays must unroll completely.)
      const uint c = min(c0 + uint(cc), pc.c - 1u);
      const uint fi = fbase + c * f_cs;
      float f[SPAN];
      for (int s = 0; s < SPAN; ++s) {
        const int fx = int(fi + uint(xs[s]));
        f[s] = oks[s] ? (is_a ? FETCH1(FB, fx) : FETCH1(FA, fx)) : 0.0;
      }
      // target a: column px0 + i + k - R = span index i + k; target b: i - k + 2R.
      for (int i = 0; i < PX; ++i)
        for (int k = 0; k < D; ++k)
          acc[i][cc] = fma(g[i][k], f[is_a ? i + k : i - k + 2 * R], acc[i][cc]);
    }
  }

  const float inv_c = 1.0 / float(pc.c);
  for (int i = 0; i < PX; ++i) {
    const int px = px0 + i;
    for (int cc = 0; cc < CB; ++cc) {
      const uint c = c0 + uint(cc);
      if (px >= W || c >= pc.c) continue;
      const float v = acc[i][cc] * inv_c;
      const uint pix = uint(py) * pc.w + uint(px);
      if (is_a) {
        const uint o = pc.da_off + n * pc.da_ns + c * pc.da_cs + pix;
        DA[o] = pc.accumulate != 0u ? DA[o] + v : v;
      } else {
        const uint o = pc.db_off + n * pc.db_ns + c * pc.db_cs + pix;
        DB[o] = pc.accumulate != 0u ? DB[o] + v : v;
      }
    }
  }
}

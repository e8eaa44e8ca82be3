#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_shuffle : require
#extension GL_EXT_control_flow_attributes : require
// Register-blocked conv2d weight/bias gradient, pass 1 of 2 (conv2d_reduce_partials.comp
// sums the chunks in a fixed order). Operands packed by conv2d_pack_input.comp, 8 channels
// a pixel: x zero-padded by the conv's padding, g = dy * LReLU'(y) unpadded (zero columns
// on the right). A workgroup is one subgroup of LANES = 8 or 16 lanes (16 where the device's
// subgroups are 16 wide); it owns 8 OB output channels (blocks ob .. ob + OB - 1), 8 input
// channels (block cb) and one kernel row ky, and sums over the output rows
// [chunk * rows_per_chunk, ...) of the flattened N*Ho rows. A slot is P pixels of a row,
// x0 + j * PSTEP (j < P, PSTEP = DIL for stride 1, so the K taps of a kernel row reuse
// P + K - 1 loaded x pixels); a lane takes Q slots an iteration and accumulates 8 x 8 x K
// OB products per pixel. The lanes' sums meet in a butterfly of subgroupShuffleXor (a fixed
// order): no atomics, deterministic.
// Loops per invocation: rows_per_chunk * segments (a few thousand at most).
#include "common.glsl"
layout(local_size_x_id = 11) in;
layout(constant_id = 0) const int K = 3;
layout(constant_id = 1) const int STRIDE = 1;
layout(constant_id = 2) const int DIL = 1;
layout(constant_id = 3) const int P = 4;
// FLAT: the (row, column block) slots of a chunk in one flat range, 8 a step, a lane's row
// and column from its slot; taken where a row has few column blocks (a small level), which
// would leave most lanes idle in the row-by-row loop.
layout(constant_id = 4) const bool FLAT = false;
// DIRECT: one chunk in all, so the butterfly's sums are the gradient: they go straight to
// dW (OIHW, binding 2) and dB (binding 3), added when pc.accumulate, with no reduction pass.
layout(constant_id = 5) const bool DIRECT = false;
// Q: pieces (slots) a lane takes an iteration in the FLAT loop (1 in the row loop).
layout(constant_id = 6) const int Q = 1;
// Output / input channels that exist when the conv has fewer than 8 (one block: a flow
// prediction's 2 outputs, an image's 3 inputs): the others' products are not computed.
layout(constant_id = 7) const int NO = 8;
layout(constant_id = 8) const int NI = 8;
// ALL_ROWS (stride 1, K = 3): a workgroup takes every kernel row (gl_WorkGroupID.z = 0), so
// each fetched g pixel serves K times the products (x's rows are fetched per kernel row
// as before): ~2x fewer texel fetches a product; the sums K times as many.
layout(constant_id = 9) const bool ALL_ROWS = false;
// STACKED (FLAT, ALL_ROWS, dilation 1; the host: Ho and every chunk's rows multiples of
// Q): a lane's Q pieces are the same columns of output rows oy .. oy + Q - 1, whose 3
// kernel rows read x rows oy .. oy + Q + 1: Q + 2 x rows fetched instead of 3 Q.
layout(constant_id = 10) const bool STACKED = false;
layout(constant_id = 11) const int LANES = 8;
// OB: output blocks of 8 channels a workgroup (1 or 2; 2 with NO = 8): each fetched x pixel
// serves twice the products (gl_WorkGroupID.y's output index counts pairs of blocks; a
// pair's second block past ncb_g has g = 0 and stores nothing).
layout(constant_id = 12) const int OB = 1;
// Packed operands as RGBA32F uniform texel buffers (a vector gather a fetch on lavapipe).
TEXELS(0, XP)
TEXELS(1, GP)
TENSOR_BUFFER(2, Part)  // per-chunk partial sums, or dW when DIRECT
TENSOR_BUFFER(3, DB)    // DIRECT only
// dW and dB again as R32F texels, for DIRECT's accumulating reads (a gather instead of a
// storage load's per-lane loop; each entry is read by the lane that then writes it). Any
// texels where nothing reads them.
TEXELS(4, PartR)
TEXELS(5, DBR)
layout(push_constant) uniform PC {
  uint xp_off8, gp_off8, part_off;
  uint ncb_x, cb0, hp, wp, ncb_g, ho, wpg, wo;  // x packed: ncb_x blocks from block cb0
  uint cin, cout, rows_per_chunk, total_rows, segs, n_entries, n_w;
  uint x_sncb;  // channel blocks a sample of XP holds (ncb_x, or more in a dense block's mirror)
  uint g_hp;    // rows a plane of GP (ho, or more: grad-input's zero-padded packing)
  uint n_inv;   // column blocks a row (FLAT)
  float inv_ninv, inv_ho;  // 1 / n_inv, 1 / ho (FLAT: divisions in float, corrected)
  uint accumulate, db_off;  // DIRECT
} pc;

#define MAXK 5
#define MAXP 8
#define MAXQ 4
#define MAXKR 3  // kernel rows a workgroup takes (ALL_ROWS: K = 3)
#define MAXOB 2
// Output channels a workgroup: NO of a lone block, else 8 OB.
const int NOW = OB > 1 ? 8 * OB : NO;
// The products one (output, input) channel pair at a time (PIECES) at 16 lanes.
const bool PAIR_ORDER = LANES > 8;

// The 8 floats of block i (texels 2i, 2i + 1).
#define DEFINE_LOAD8(T)                                             \
  void load8_##T(uint i, out float f[8]) {                          \
    vec4 a = FETCH4(T, 2u * i), b = FETCH4(T, 2u * i + 1u);          \
    f[0] = a.x; f[1] = a.y; f[2] = a.z; f[3] = a.w;                 \
    f[4] = b.x; f[5] = b.y; f[6] = b.z; f[7] = b.w;                 \
  }
DEFINE_LOAD8(GP)
DEFINE_LOAD8(XP)


// x of piece q, kernel row r, pixel j, tap kx, input channel i (as PIECES loaded it).
#define GW_X(q, r, j, kx, i) \
  (stacked ? xp[q + r][j + kx][i] : STRIDE == 1 ? xin[r][q][j + kx][i] : xs[q][kx][j][i])

// One lane's Q pieces of P pixels (piece q: x0 from its column block inv[q]; xrow[q],
// grow[q]: its row of x and g; live[q] = false zeroes g, a padding lane): products into
// acc, g into accb. Each of a lane's 8 x 8 x K sums is loaded, updated Q P times and
// stored (they do not fit in registers), so the larger Q P, the less of that traffic a
// product. PAIR_ORDER (16 lanes, where it was measured): the products go one (output,
// input) channel pair at a time, its K x KR sums in registers while each g and x value of
// the pieces is read once for all the taps it takes (4 % faster in a step than one output
// channel's 8 sums a tap, which re-read x a product). A sum's products go in (q, j) order
// either way, so the sums are the same.
#define PIECES()                                                                             \
  {                                                                                          \
    float g[MAXQ][MAXP][8 * MAXOB];                                                          \
    float xin[MAXKR][MAXQ][MAXP + MAXK - 1][8]; /* [kernel row r][piece][pixel][channel] */ \
    float xs[MAXQ][MAXK][MAXP][8]; /* stride 2: x of (tap kx, pixel j) */                    \
    float xp[MAXKR + MAXQ - 1][MAXP + MAXK - 1][8]; /* STACKED: x rows oy .. oy + Q + 1 */   \
    [[unroll]] for (int q = 0; q < Q; ++q) {                                                 \
      const uint x0 = STRIDE == 1 ? (inv[q] / uint(DIL)) * uint(P * DIL) + inv[q] % uint(DIL) \
                                  : inv[q] * uint(P);                                        \
      [[unroll]] for (int j = 0; j < P; ++j) {                                               \
        [[unroll]] for (int h = 0; h < OB; ++h) {                                            \
          float g8[8];                                                                       \
          load8_GP(grow[q] + (h > 0 && pair_full ? g_plane : 0u) + x0 + uint(j) * PSTEP, g8);   \
          const bool lv = live[q] && (h == 0 || pair_full);                                  \
          [[unroll]] for (int o = 0; o < 8; ++o) g[q][j][h * 8 + o] = lv ? g8[o] : 0.0;      \
        }                                                                                    \
      }                                                                                      \
      if (stacked) {                                                                         \
        if (q == 0)                                                                          \
          [[unroll]] for (int t = 0; t < KR + Q - 1; ++t)                                    \
            [[unroll]] for (int m = 0; m < P + K - 1; ++m)                                   \
              load8_XP(xrow[0] + uint(t) * pc.wp + x0 + uint(m), xp[t][m]);                 \
      } else if (STRIDE == 1) {                                                              \
        [[unroll]] for (int r = 0; r < KR; ++r)                                              \
          [[unroll]] for (int m = 0; m < P + K - 1; ++m)                                     \
            load8_XP(xrow[q] + uint(r * DIL) * pc.wp + x0 + uint(m * DIL), xin[r][q][m]);   \
      } else {                                                                               \
        [[unroll]] for (int kx = 0; kx < K; ++kx)                                            \
          [[unroll]] for (int j = 0; j < P; ++j)                                             \
            load8_XP(xrow[q] + uint(STRIDE) * (x0 + uint(j)) + uint(kx * DIL), xs[q][kx][j]); \
      }                                                                                      \
    }                                                                                        \
    if (do_bias) {                                                                           \
      [[unroll]] for (int q = 0; q < Q; ++q)                                                 \
        [[unroll]] for (int j = 0; j < P; ++j)                                               \
          [[unroll]] for (int o = 0; o < NOW; ++o) accb[o] += g[q][j][o];                    \
    }                                                                                        \
    if (PAIR_ORDER) {                                                                       \
      [[unroll]] for (int o = 0; o < NOW; ++o)                                              \
      [[unroll]] for (int i = 0; i < NI; ++i)                                               \
        [[unroll]] for (int q = 0; q < Q; ++q)                                              \
          [[unroll]] for (int j = 0; j < P; ++j)                                            \
            [[unroll]] for (int r = 0; r < KR; ++r)                                         \
              [[unroll]] for (int kx = 0; kx < K; ++kx)                                     \
                acc[r][kx][o][i] = fma(g[q][j][o], GW_X(q, r, j, kx, i), acc[r][kx][o][i]); \
    } else {                                                                                \
      [[unroll]] for (int r = 0; r < KR; ++r)                                               \
      [[unroll]] for (int kx = 0; kx < K; ++kx)                                             \
        [[unroll]] for (int o = 0; o < NOW; ++o)                                            \
          [[unroll]] for (int q = 0; q < Q; ++q)                                            \
            [[unroll]] for (int j = 0; j < P; ++j)                                          \
              [[unroll]] for (int i = 0; i < NI; ++i)                                       \
                acc[r][kx][o][i] = fma(g[q][j][o], GW_X(q, r, j, kx, i), acc[r][kx][o][i]); \
    }                                                                                       \
  }

// The packed rows of image n that output row oy reads: x (block cb, kernel row ky), g (block ob).
uint x_row(uint n, uint cb, uint oy, uint ky) {
  return pc.xp_off8 + ((n * pc.x_sncb + cb) * pc.hp + oy * uint(STRIDE) + ky * uint(DIL)) * pc.wp;
}
uint g_row(uint n, uint ob, uint oy) {
  return pc.gp_off8 + ((n * pc.ncb_g + ob) * pc.g_hp + oy) * pc.wpg;
}

void main() {
  // The epilogue's push constants, read once here: lavapipe loads a push constant as a
  // 16-lane gather, and NIR does not merge the loads of the unrolled epilogue's branches.
  const uint cout = pc.cout, cin = pc.cin, db_off = pc.db_off, n_w = pc.n_w,
             part_off = pc.part_off, n_entries = pc.n_entries, cb0 = pc.cb0;
  const bool accumulate = pc.accumulate != 0u;
  const uint lane = gl_SubgroupInvocationID;
  const uint chunk = gl_WorkGroupID.x;
  // Kernel rows ky0 .. ky0 + KR - 1 (all of them, or row gl_WorkGroupID.z).
  const bool all_rows = ALL_ROWS && STRIDE == 1 && K <= MAXKR;
  const int KR = all_rows ? K : 1;
  const bool stacked = STACKED && FLAT && all_rows && DIL == 1;
  const uint ky = all_rows ? 0u : gl_WorkGroupID.z;
  const uint obp = gl_WorkGroupID.y / pc.ncb_x, cb = gl_WorkGroupID.y - obp * pc.ncb_x;
  const uint ob = obp * uint(OB);  // the first output block
  // The second block of a pair exists, and the distance to its g plane.
  const bool pair_full = OB > 1 && ob + 1u < pc.ncb_g;
  const uint g_plane = pc.g_hp * pc.wpg;
  const uint PSTEP = STRIDE == 1 ? uint(DIL) : 1u;
  const bool do_bias = pc.cb0 + cb == 0u && ky == 0u;

  float acc[MAXKR][MAXK][8 * MAXOB][8];  // [kernel row - ky][kx][co][ci]
  float accb[8 * MAXOB];
  [[unroll]] for (int r = 0; r < KR; ++r)
    [[unroll]] for (int kx = 0; kx < K; ++kx)
      [[unroll]] for (int o = 0; o < 8 * OB; ++o)
        [[unroll]] for (int i = 0; i < 8; ++i) acc[r][kx][o][i] = 0.0;
  [[unroll]] for (int o = 0; o < 8 * OB; ++o) accb[o] = 0.0;

  const uint r0 = chunk * pc.rows_per_chunk, r1 = min(pc.total_rows, r0 + pc.rows_per_chunk);
  if (stacked) {
    // A slot a lane an iteration: (Q rows, column block) slots s + lane.
    const uint s1 = (r1 - r0) / uint(Q) * pc.n_inv;
    for (uint s = 0; s < s1; s += uint(LANES)) {
      uint inv[MAXQ], xrow[MAXQ], grow[MAXQ];
      bool live[MAXQ];
      const uint sq = s + lane;
      const uint rel = min(sq, s1 - 1u);
      const uint dr = div_small(rel, pc.n_inv, pc.inv_ninv);
      const uint r = r0 + uint(Q) * dr, n = div_small(r, pc.ho, pc.inv_ho), oy = r - n * pc.ho;
      [[unroll]] for (int q = 0; q < Q; ++q) {
        live[q] = sq < s1;
        inv[q] = rel - dr * pc.n_inv;
        xrow[q] = x_row(n, cb, oy + uint(q), ky);
        grow[q] = g_row(n, ob, oy + uint(q));
      }
      PIECES()
    }
  } else if (FLAT) {
    // Q slots a lane an iteration: slots s + LANES q + lane.
    const uint s1 = (r1 - r0) * pc.n_inv;
    for (uint s = 0; s < s1; s += uint(LANES * Q)) {
      uint inv[MAXQ], xrow[MAXQ], grow[MAXQ];
      bool live[MAXQ];
      [[unroll]] for (int q = 0; q < Q; ++q) {
        // Lanes past the chunk's end read a copy of its last slot with g = 0.
        const uint sq = s + uint(LANES * q) + lane;
        live[q] = sq < s1;
        const uint rel = min(sq, s1 - 1u);
        const uint dr = div_small(rel, pc.n_inv, pc.inv_ninv);
        inv[q] = rel - dr * pc.n_inv;
        const uint r = r0 + dr, n = div_small(r, pc.ho, pc.inv_ho), oy = r - n * pc.ho;
        xrow[q] = x_row(n, cb, oy, ky);
        grow[q] = g_row(n, ob, oy);
      }
      PIECES()
    }
  } else {  // row by row, one slot a lane (the host sets Q = 1 here)
    for (uint r = r0; r < r1; ++r) {
      const uint n = r / pc.ho, oy = r - n * pc.ho;
      uint inv[MAXQ], xrow[MAXQ], grow[MAXQ];
      bool live[MAXQ];
      xrow[0] = x_row(n, cb, oy, ky);
      grow[0] = g_row(n, ob, oy);
      live[0] = true;
      for (uint seg = 0; seg < pc.segs; ++seg) {
        inv[0] = seg * uint(LANES) + lane;
        PIECES()
      }
    }
  }

  // Butterfly over the lanes (fixed order); lane l < 8 keeps entry i == l, and one store a
  // (kx, o) writes all 8 (a storage-buffer store costs a per-lane loop however many lanes
  // are active: 8x fewer stores than one per entry). With 16 lanes, lanes 8-15 keep output
  // channel o + 1's entry i == l - 8, so one store writes 16 entries (half the stores).
  const int OSTEP = LANES == 16 ? 2 : 1;
  const uint li = lane & 7u, hi = LANES == 16 ? lane >> 3 : 0u;
  const uint pbase = part_off + chunk * n_entries;
  const uint ci = (cb0 + cb) * 8u + li;
  [[unroll]] for (int r = 0; r < KR; ++r)
  [[unroll]] for (int kx = 0; kx < K; ++kx)
    [[unroll]] for (int o = 0; o < NOW; o += OSTEP) {
      float mine = 0.0;
      [[unroll]] for (int h2 = 0; h2 < OSTEP; ++h2) {
        if (o + h2 >= NOW) continue;
        [[unroll]] for (int i = 0; i < NI; ++i) {
          float v = acc[r][kx][o + h2][i];
          v += subgroupShuffleXor(v, 1u);
          v += subgroupShuffleXor(v, 2u);
          v += subgroupShuffleXor(v, 4u);
          if (LANES == 16) v += subgroupShuffleXor(v, 8u);
          mine = lane == uint(h2 * 8 + i) ? v : mine;
        }
      }
      const uint co = ob * 8u + uint(o) + hi;
      const bool mine_exists = LANES == 16 ? uint(o) + hi < uint(NOW) : lane < 8u;
      if (mine_exists && co < cout && ci < cin) {
        const uint e = pbase + ((co * cin + ci) * uint(K) + ky + uint(r)) * uint(K) + uint(kx);
        Part[e] = DIRECT && accumulate ? FETCH1(PartR, e) + mine : mine;
      }
    }
  if (do_bias)
  [[unroll]] for (int h = 0; h < OB; ++h) {
    float mine = 0.0;
    [[unroll]] for (int o = 0; o < (OB > 1 ? 8 : NO); ++o) {
      float v = accb[h * 8 + o];
      v += subgroupShuffleXor(v, 1u);
      v += subgroupShuffleXor(v, 2u);
      v += subgroupShuffleXor(v, 4u);
      if (LANES == 16) v += subgroupShuffleXor(v, 8u);
      mine = lane == uint(o) ? v : mine;
    }
    const uint co = (ob + uint(h)) * 8u + lane;
    if (lane < 8u && co < cout) {
      if (DIRECT)
        DB[db_off + co] = accumulate ? FETCH1(DBR, db_off + co) + mine : mine;
      else
        Part[pbase + n_w + co] = mine;
    }
  }
}

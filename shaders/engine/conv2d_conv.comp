#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_shuffle : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
// Register-blocked conv2d on packed operands (the forward pass, and the gradient by the
// input as a stride-1 conv of dy with transposed, flipped weights).
//   input:   conv2d_pack_input.comp layout: zero-padded, 8 channels a pixel (no bounds checks)
//   weights: conv2d_pack_weights.comp layout: 8 M output channels a block
// A workgroup is one subgroup of LANES = 8 or 16 lanes (the shader needs subgroupSize >=
// LANES; 16 where the device's subgroups are 16 wide: lavapipe at 512 bits). It computes
// C = 8 M output channels (block gl_WorkGroupID.z); each lane R rows x P pixels of its own
// slot. Slots enumerate (image, row block, column block) in one flat range and a workgroup
// takes LANES consecutive ones, so a small image (the 2 x 2 coarsest level) or a row end
// does not leave lanes idle: the lanes' loads and stores are per lane anyway.
// Lane l loads the 8 input channels of output channel 8 mm + l (16 lanes: of two blocks mm
// at once, lanes 8-15 the second); subgroupShuffle with a constant lane (a register permute
// on lavapipe, far cheaper than a memory load) hands it to every lane. Stride 1: a lane's pixels are x0 + j * DIL, so the K taps of a
// row reuse P + K - 1 loaded pixels, and the products go in one output channel at a time
// (its R x P accumulators stay in registers; faster than tap by tap on lavapipe).
// The inner loops have constant trip counts (spec constants) and are unrolled; the only
// runtime loop is over input channel groups (cin / 8 iterations per invocation, far below
// the 65,535 loop limit).
#include "common.glsl"
layout(local_size_x_id = 10) in;
#define MAXP 8
#define MAXK 5
#define MAXM 4
#define MAXC (8 * MAXM)
#define MAXR 8
layout(constant_id = 0) const int K = 3;
layout(constant_id = 1) const int STRIDE = 1;
// DIL 0: the dilation is the push constant's dil, so that the dilated convs of every
// rate share one pipeline (fewer pipelines to build; the index arithmetic is not the cost).
layout(constant_id = 2) const int DIL = 1;
layout(constant_id = 3) const int P = 4;
layout(constant_id = 4) const int M = 2;
layout(constant_id = 5) const int R = 1;  // output rows an invocation: oy0 + r * RSTEP
// Y += the conv (a chunk of input channels after the first, or a caller's accumulation).
// A constant, not a push constant: lavapipe runs both sides of a branch under a mask, so a
// runtime flag would cost a load of Y for every output either way.
layout(constant_id = 6) const bool ACCUM = false;
// Output channels of the block that exist (a narrow conv, e.g. cout 2: the others' products
// are not computed) and input channels of a dispatch's only channel block (cin < 8: the
// zero padding is not multiplied).
layout(constant_id = 7) const int NCH = 8 * MAXM;
layout(constant_id = 8) const int CU = 8;
// Both packed operands are uniform texel buffers (RGBA32F) read 8 floats at a time: on
// lavapipe a texel fetch is a vector gather, while a storage-buffer load is a per-lane loop.
TEXELS(0, XP)
TEXELS(1, WP)
TEXELS(2, Bs)  // R32F: the bias (or anything, unread, without one)
TENSOR_BUFFER(3, Y)
// Y again as texels, for ACCUM's reads: RGBA32F (YR, VEC4_STORE) and R32F (YR1, the other
// stores). On lavapipe a texel fetch is a vector gather and a storage load a per-lane loop.
// Each invocation reads its own outputs before it writes them, and no other invocation
// touches them. The host binds any texels where the shader does not read them.
TEXELS(4, YR)
TEXELS(5, YR1)
// VEC4_STORE (P = 4 consecutive pixels a lane, every Y offset and stride a multiple of 4):
// a row's 4 outputs go out as one store of two 64-bit words (Y4 aliases Y): on lavapipe a
// storage store is a per-lane loop over its components, so fewer loops and components.
layout(constant_id = 9) const bool VEC4_STORE = false;
layout(constant_id = 10) const int LANES = 8;
// Output blocks of 8 channels one lane's weight load covers (2 with 16 lanes and M >= 2).
const int WB = LANES > 8 && M >= 2 ? 2 : 1;
// The stride-1 body's products input pixel by input pixel (below) at 16 lanes.
const bool PIXEL_ORDER = LANES > 8;
layout(std430, set = 0, binding = 3) buffer Y4_buf { u64vec2 Y4[]; };
layout(push_constant) uniform PC {
  uint xp_off8, wp_off8, b_off, y_off, y_cs, y_ns;
  // ncb channel blocks packed (from block cb0 of the w_ncb the weights hold); output block
  // z of this dispatch is block ob0 + z of the weights and bias, channel z * C + ch of Y.
  uint ncb, w_ncb, cb0, ob0, hp, wp, cout, ho, wo, nby;
  uint has_bias, lrelu;  // Y = lrelu?(conv + bias? + (ACCUM ? Y : 0))
  uint x_sncb;  // channel blocks a sample of XP holds (ncb, or more in a dense block's mirror)
  uint n_inv, slots;  // column blocks a row; slots in all (n * nby * n_inv)
  uint dil;  // the dilation where DIL is 0
} pc;


// The 8 floats of block i (texels 2i, 2i + 1).
#define DEFINE_LOAD8(T)                                             \
  void load8_##T(uint i, out float f[8]) {                          \
    vec4 a = FETCH4(T, 2u * i), b = FETCH4(T, 2u * i + 1u);          \
    f[0] = a.x; f[1] = a.y; f[2] = a.z; f[3] = a.w;                 \
    f[4] = b.x; f[5] = b.y; f[6] = b.z; f[7] = b.w;                 \
  }
DEFINE_LOAD8(WP)
DEFINE_LOAD8(XP)


void main() {
  // The epilogue's push constants, read once here: lavapipe loads a push constant as a
  // 16-lane gather, and NIR does not merge the loads of the unrolled epilogue's branches.
  const uint cout = pc.cout, ho = pc.ho, wo = pc.wo, y_off = pc.y_off, y_cs = pc.y_cs,
             y_ns = pc.y_ns, b_off = pc.b_off, ob0 = pc.ob0;
  const bool has_bias = pc.has_bias != 0u, lrelu_on = pc.lrelu != 0u;
  const uint wp = pc.wp, ncb = pc.ncb;  // (and the loop's)
  const uint lane = gl_SubgroupInvocationID;
  // This lane's slot; lanes past the last compute a copy of it (in-bounds loads) and store
  // nothing.
  const uint slot = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * uint(LANES) + lane;
  if (slot - lane >= pc.slots) return;  // a whole workgroup past the end (grid rounding)
  const bool live = slot < pc.slots;
  const uint sl = live ? slot : pc.slots - 1u;
  const uint inv = sl % pc.n_inv, rowblk = sl / pc.n_inv;
  const uint dil = DIL > 0 ? uint(DIL) : pc.dil;
  // Pixel j of this lane is x0 + j * PSTEP.
  const uint PSTEP = STRIDE == 1 ? dil : 1u;
  const uint x0 = STRIDE == 1 ? (inv / dil) * uint(P) * dil + inv % dil : inv * uint(P);
  const uint ob = gl_WorkGroupID.z;
  const uint n = rowblk / pc.nby, by = rowblk - n * pc.nby;
  // Rows like pixels: stride 1 takes rows oy0 + r * DIL, so the kernel rows of the R output
  // rows share R + K - 1 loaded input rows.
  const uint RSTEP = STRIDE == 1 ? dil : 1u;
  const uint oy0 = STRIDE == 1 ? (by / dil) * uint(R) * dil + by % dil : by * uint(R);
  const uint plane = pc.hp * wp;

  float acc[MAXR][MAXP][MAXC];
  [[unroll]] for (int r = 0; r < R; ++r)
    [[unroll]] for (int j = 0; j < P; ++j)
      [[unroll]] for (int ch = 0; ch < 8 * M; ++ch) acc[r][j][ch] = 0.0;

  const uint xbase = pc.xp_off8 + n * pc.x_sncb * plane + oy0 * uint(STRIDE) * wp + x0 * uint(STRIDE);
  // (16 lanes, M = 1: lanes 8-15 load lanes 0-7's weights.)
  const uint wbase = pc.wp_off8 + ((pc.ob0 + ob) * pc.w_ncb + pc.cb0) * uint(K * K * M * 8) + lane % uint(8 * WB);
  for (uint cb = 0; cb < ncb; ++cb) {
    const uint cbase = xbase + cb * plane;
    if (STRIDE == 1) {
      // Input pixel (t, m): loaded once, used by every (r, ky, kx).
      float xin[MAXR + MAXK - 1][MAXP + MAXK - 1][8];
      [[unroll]] for (int t = 0; t < R + K - 1; ++t)
        [[unroll]] for (int m = 0; m < P + K - 1; ++m)
          load8_XP(cbase + uint(t) * dil * wp + uint(m) * dil, xin[t][m]);
      // Every weight of this channel block: (tap, mm) -> the 8 input channels of output
      // channel 8 mm + lane.
      float wv[MAXK * MAXK][MAXM][8];
      [[unroll]] for (int t = 0; t < K * K; ++t)
        [[unroll]] for (int mw = 0; mw < M / WB; ++mw)
          load8_WP(wbase + ((cb * uint(K * K) + uint(t)) * uint(M) + uint(mw * WB)) * 8u, wv[t][mw]);
      // One output channel at a time: its R x P accumulators can stay in registers while
      // all 8 x K x K products of the block go in. PIXEL_ORDER (16 lanes, where it was
      // measured): within a channel c, its K x K weights are shuffled once and each input
      // pixel (t, m) is read once for every product it takes (3-15 % faster at 16 lanes than
      // tap by tap, which re-reads x from the stack a product; at 8 lanes no faster, and its
      // pipelines take twice as long to build). An output's products go in tap order
      // (ky, kx) either way, so the sums are the same.
      [[unroll]] for (int mm = 0; mm < M; ++mm) {
#define CHAN(L)                                                                        \
  if (mm * 8 + L < NCH)                                                                \
  [[unroll]] for (int c = 0; c < CU; ++c) {                                            \
    if (PIXEL_ORDER) {                                                                 \
      float wb[MAXK * MAXK];                                                           \
      [[unroll]] for (int t = 0; t < K * K; ++t)                                       \
        wb[t] = subgroupShuffle(wv[t][mm / WB][c], (mm % WB) * 8 + L);                 \
      [[unroll]] for (int t = 0; t < R + K - 1; ++t)                                   \
        [[unroll]] for (int m = 0; m < P + K - 1; ++m) {                               \
          const float xv = xin[t][m][c];                                               \
          [[unroll]] for (int ky = 0; ky < K; ++ky)                                    \
            [[unroll]] for (int kx = 0; kx < K; ++kx) {                                \
              const int r = t - ky, j = m - kx;                                        \
              if (r >= 0 && r < R && j >= 0 && j < P)                                  \
                acc[r][j][mm * 8 + L] = fma(xv, wb[ky * K + kx], acc[r][j][mm * 8 + L]); \
            }                                                                          \
        }                                                                              \
    } else {                                                                           \
      [[unroll]] for (int ky = 0; ky < K; ++ky)                                        \
        [[unroll]] for (int kx = 0; kx < K; ++kx) {                                    \
          const float wb = subgroupShuffle(wv[ky * K + kx][mm / WB][c], (mm % WB) * 8 + L); \
          [[unroll]] for (int r = 0; r < R; ++r)                                       \
            [[unroll]] for (int j = 0; j < P; ++j)                                     \
              acc[r][j][mm * 8 + L] = fma(xin[r + ky][j + kx][c], wb, acc[r][j][mm * 8 + L]); \
        }                                                                              \
    }                                                                                  \
  }
        CHAN(0) CHAN(1) CHAN(2) CHAN(3) CHAN(4) CHAN(5) CHAN(6) CHAN(7)
#undef CHAN
      }
    } else {  // stride 2: x loaded per tap
    [[unroll]] for (int ky = 0; ky < K; ++ky) {
      [[unroll]] for (int kx = 0; kx < K; ++kx) {
        const uint wt = wbase + ((cb * uint(K * K) + uint(ky * K + kx)) * uint(M)) * 8u;
        float wv[MAXM][8];
        [[unroll]] for (int mw = 0; mw < M / WB; ++mw) load8_WP(wt + uint(mw * WB) * 8u, wv[mw]);
        [[unroll]] for (int r = 0; r < R; ++r) {
          float xv[MAXP][8];
          [[unroll]] for (int j = 0; j < P; ++j)
            load8_XP(cbase + (uint(STRIDE * r) + uint(ky) * dil) * wp + uint(STRIDE * j) + uint(kx) * dil, xv[j]);
          [[unroll]] for (int mm = 0; mm < M; ++mm) {
            [[unroll]] for (int c = 0; c < CU; ++c) {
#define LANE(L)                                                                  \
  if (mm * 8 + L < NCH) {                                                        \
    const float wb = subgroupShuffle(wv[mm / WB][c], (mm % WB) * 8 + L);         \
    [[unroll]] for (int j = 0; j < P; ++j)                                       \
      acc[r][j][mm * 8 + L] = fma(xv[j][c], wb, acc[r][j][mm * 8 + L]);          \
  }
              LANE(0) LANE(1) LANE(2) LANE(3) LANE(4) LANE(5) LANE(6) LANE(7)
#undef LANE
            }
          }
        }
      }
    }
    }
  }

  [[unroll]] for (int ch = 0; ch < 8 * M; ++ch) {
    const uint co = ob * uint(8 * M) + uint(ch);
    if (co >= cout || !live) continue;
    const float bias = has_bias ? FETCH1(Bs, b_off + ob0 * uint(8 * M) + co) : 0.0;
    [[unroll]] for (int r = 0; r < R; ++r) {
      const uint oy = oy0 + uint(r) * RSTEP;
      if (oy >= ho) continue;
      const uint yb = y_off + n * y_ns + co * y_cs + oy * wo;
      if (VEC4_STORE) {  // x0 and wo multiples of 4: the 4 pixels all exist
        vec4 v = vec4(acc[r][0][ch], acc[r][1][ch], acc[r][2][ch], acc[r][3][ch]) + bias;
        if (ACCUM) v += FETCH4(YR, (yb + x0) / 4u);
        if (lrelu_on) v = vec4(lrelu(v.x), lrelu(v.y), lrelu(v.z), lrelu(v.w));
        const uvec4 b = floatBitsToUint(v);
        Y4[(yb + x0) / 4u] = u64vec2(packUint2x32(b.xy), packUint2x32(b.zw));
        continue;
      }
      [[unroll]] for (int j = 0; j < P; ++j) {
        const uint ox = x0 + uint(j) * PSTEP;
        if (ox >= wo) continue;
        const uint yi = yb + ox;
        float v = acc[r][j][ch] + bias;
        if (ACCUM) v += FETCH1(YR1, yi);
        if (lrelu_on) v = lrelu(v);
        Y[yi] = v;
      }
    }
  }
}

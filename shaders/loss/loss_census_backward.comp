#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// Census L_c backward as a gather (deterministic, no atomics), one invocation per pixel q.
// With the saved coefficient c = w psi'(dist) (loss_census_forward.comp), f(u) = u^2 / (0.1 +
// u^2), f'(u) = 0.2 u / (0.1 + u^2)^2, t(d) = d / sqrt(0.81 + d^2), t'(d) = 0.81 / (0.81 +
// d^2)^1.5: grey(q) enters its own window (d_o'(q) = g(q + o') - g(q), derivative -1) and the
// window of every p = q - o (d_o(p) = g(q) - g(p), derivative +1). The pair (q, p = q - o)
// appears in both: as q's offset o' = -o and as p's offset o, with d_{-o}(q) = -d_o(p) and
// t, f' odd, t' even, so both terms share one evaluation of U = u_o(p) = t(DA) - t(DB),
// DA = gA(q) - gA(p), DB likewise:
//   dL/dgA(q) = s sum_o (c(q) + c(q - o)) f'(U) t'(DA)
//   dL/dgB(q) = -s sum_o (c(q) + c(q - o)) f'(U) t'(DB)
// with s = gL / norm[dir] and zero padding (c = 0 and RGB = 0 outside); then
// dL/dRGB = 255 (0.2989, 0.5870, 0.1140) dL/dgrey. o = 0 gives U = 0, f'(0) = 0. The d are
// recomputed from RGB differences exactly as in the forward.
// Flags: bit0 write GA, bit1 write GB, bit2/3 accumulate into GA/GB.
// An invocation takes PX = 4 consecutive pixels of a row: their 7 x 7 windows cover 7 x 10
// positions, each fetched once (7 values: c, RGB of A and B) instead of once a pixel and
// tap (on lavapipe the fetches, not the arithmetic, are the cost). Every pixel's sums run
// over the taps in the same order as one pixel an invocation would.
#include "common.glsl"
layout(local_size_x = 64) in;
// The 49-tap reads as R32F uniform texel buffers (a vector gather on lavapipe, not a
// per-lane loop with bounds checks).
TEXELS(0, A)
TEXELS(1, B)
TEXELS(2, S)
TENSOR_BUFFER_RO(3, NORM)
TENSOR_BUFFER_RO(4, GLOSS)
TENSOR_BUFFER(5, GA)
TENSOR_BUFFER(6, GB)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint s_off, s_ns, norm_off, gloss_off;
  uint ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint half_n, h, w, flags, tiles_x;  // tiles_x: ceil(w / PX)
} pc;
const int PX = 4;
const int SPAN = PX + 6;  // columns of the PX windows

const vec3 kGrey = vec3(255.0 * 0.2989, 255.0 * 0.5870, 255.0 * 0.1140);
vec3 rgb_a_at(uint o) {
  return vec3(FETCH1(A, o), FETCH1(A, o + pc.a_cs),
              FETCH1(A, o + 2u * pc.a_cs));
}
vec3 rgb_b_at(uint o) {
  return vec3(FETCH1(B, o), FETCH1(B, o + pc.b_cs),
              FETCH1(B, o + 2u * pc.b_cs));
}
float fprime(float u) {
  float q = 0.1 + u * u;
  return 0.2 * u / (q * q);
}

void main() {
  const uint i = gl_GlobalInvocationID.x;
  const uint rows = pc.h * pc.tiles_x;
  if (i >= 2u * pc.half_n * rows) return;
  const uint n = i / rows, t = i - n * rows;
  const int y = int(t / pc.tiles_x), x0 = int(t - uint(y) * pc.tiles_x) * PX;
  const uint dir = n / pc.half_n;
  const uint ia = pc.a_off + n * pc.a_ns, ib = pc.b_off + n * pc.b_ns;
  const uint is = pc.s_off + n * pc.s_ns;
  // The PX centres (a pixel past the row's end computes a copy of the last and stores nothing).
  float cq[PX];
  vec3 aq[PX], bq[PX];
  [[unroll]] for (int j = 0; j < PX; ++j) {
    const uint p = uint(y) * pc.w + uint(min(x0 + j, int(pc.w) - 1));
    cq[j] = FETCH1(S, is + p);
    aq[j] = rgb_a_at(ia + p);
    bq[j] = rgb_b_at(ib + p);
  }
  float acc_a[PX], acc_b[PX];
  [[unroll]] for (int j = 0; j < PX; ++j) {
    acc_a[j] = 0.0;
    acc_b[j] = 0.0;
  }
  // Pixel j's tap (oy, ox) reads position (y - oy, x0 + j - ox), span column j - ox + 3. A
  // position outside the image reads the first centre (a safe address) and is replaced by
  // zero (zero padding: RGB = 0, c = 0).
  for (int oy = -3; oy <= 3; ++oy) {
    const int ry = y - oy;
    const bool row_in = uint(ry) < pc.h;
    float cp[SPAN];
    vec3 pa[SPAN], pb[SPAN];
    bool in_img[SPAN];
    [[unroll]] for (int m = 0; m < SPAN; ++m) {
      const int rx = x0 + m - 3;
      in_img[m] = row_in && uint(rx) < pc.w;
      const uint p = in_img[m] ? uint(ry) * pc.w + uint(rx) : uint(y) * pc.w + uint(x0);
      cp[m] = FETCH1(S, is + p);
      pa[m] = rgb_a_at(ia + p);
      pb[m] = rgb_b_at(ib + p);
    }
    [[unroll]] for (int j = 0; j < PX; ++j)
      [[unroll]] for (int k = 0; k < 7; ++k) {
        const int m = j + 6 - k;  // ox = k - 3: span column j - ox + 3
        const bool inside = in_img[m];
        float kk = cq[j] + (inside ? cp[m] : 0.0);
        float da = dot(kGrey, aq[j] - (inside ? pa[m] : vec3(0.0)));
        float db = dot(kGrey, bq[j] - (inside ? pb[m] : vec3(0.0)));
        float ra = inversesqrt(0.81 + da * da), rb = inversesqrt(0.81 + db * db);
        float kf = kk * fprime(da * ra - db * rb);
        acc_a[j] += kf * (0.81 * ra * ra * ra);
        acc_b[j] -= kf * (0.81 * rb * rb * rb);
      }
  }
  const float s = GLOSS[pc.gloss_off] / NORM[pc.norm_off + dir];
  [[unroll]] for (int j = 0; j < PX; ++j) {
    if (x0 + j >= int(pc.w)) continue;
    const uint p = uint(y) * pc.w + uint(x0 + j);
    if ((pc.flags & 1u) != 0u) {
      uint o = pc.ga_off + n * pc.ga_ns + p;
      for (uint c = 0u; c < 3u; ++c) {
        float gv = s * kGrey[c] * acc_a[j];
        GA[o + c * pc.ga_cs] = (pc.flags & 4u) != 0u ? GA[o + c * pc.ga_cs] + gv : gv;
      }
    }
    if ((pc.flags & 2u) != 0u) {
      uint o = pc.gb_off + n * pc.gb_ns + p;
      for (uint c = 0u; c < 3u; ++c) {
        float gv = s * kGrey[c] * acc_b[j];
        GB[o + c * pc.gb_cs] = (pc.flags & 8u) != 0u ? GB[o + c * pc.gb_cs] + gv : gv;
      }
    }
  }
}

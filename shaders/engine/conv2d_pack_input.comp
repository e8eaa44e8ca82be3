#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_control_flow_attributes : require
// Packs a conv input (any NCHW view) into the layout the register-blocked conv kernel
// reads: zero-padded, channels in groups of 8 (32 bytes a pixel, two RGBA32F texels),
//   packed[(((n * p_sncb + cb) * hp + u) * wp + v) * 8 + c] = src[n][8 cb + c][t / up][s / up]
// with t = u - pad, s = v - pad, where t, s >= 0, divisible by `up` and inside the source,
// else 0 (also for channels past c). up = 2 inserts zeros between the rows and columns of
// the source: the input of a stride-2 conv's gradient as a stride-1 conv. When lrelu_grad
// is set the value is multiplied by LReLU'(y) (y a view of the source's shape), so the
// fused LReLU's backward costs nothing extra.
#include "common.glsl"
// Workgroup (x, y): 64 pixels of the padded plane of image n = y / ncb, channel block
// cb = y % ncb (a 2-D grid: a 1-D one would pass maxComputeWorkGroupCount at full
// resolution). The row u = r / wp is divided in float and corrected; UP and LRELU_GRAD
// are spec constants.
layout(local_size_x = 64) in;
layout(constant_id = 0) const int UP = 1;
layout(constant_id = 1) const bool LRELU_GRAD = false;
// VEC4 (UP = 1, w and every source offset a multiple of 4): the sources are bound as
// RGBA32F and an invocation takes a unit of its padded row: one border pixel (zeros, no
// fetch) or 4 interior pixels from one texel a channel (4x fewer fetch calls, each a
// function of a bounds check, 8 per-lane loads and a transpose). A row's units: pad left
// pixels, w / 4 groups, then the pixels right of the source (wp - pad - w). inv_wp is then
// 1 / (units a row).
layout(constant_id = 2) const bool VEC4 = false;
// FLAT: the 64 invocations of a workgroup take consecutive units of all planes in one flat
// range (the 2-D grid gives each plane whole workgroups: a 4 x 4 padded plane left 48 of 64
// lanes idle, and small levels pack thousands of such planes a step).
layout(constant_id = 3) const bool FLAT = false;
// Sources read as R32F uniform texel buffers (a vector gather on lavapipe, not a per-lane loop).
TEXELS(0, S)
TEXELS(1, Yf)
// One 32-byte store a pixel: lavapipe's storage-buffer store is a per-lane loop, so the
// widest store (u64vec4) halves its cost per float.
layout(std430, set = 0, binding = 2) writeonly buffer P_buf { u64vec4 Pk[]; };
layout(push_constant) uniform PC {
  uint s_off, s_cs, s_ns, y_off, y_cs, y_ns, p_off8;
  uint c, h, w, ncb, hp, wp, pad;
  float inv_wp;  // 1 / wp
  uint p_sncb;   // channel blocks a sample of the destination holds (ncb, or more: a mirror)
  uint flat_total;  // FLAT: units of all planes (n * ncb * units a plane, < 2^24)
  float inv_units, inv_ncb;  // FLAT: 1 / (units a plane), 1 / ncb
} pc;
// The push constants as locals, read once at the top of a function: lavapipe loads a push
// constant as a 16-lane gather, and NIR does not merge the loads of unrolled branches.
#define READ_PC()                                                                           \
  const uint src_off = pc.s_off, src_cs = pc.s_cs, src_ns = pc.s_ns, yf_off = pc.y_off,     \
             yf_cs = pc.y_cs, yf_ns = pc.y_ns, dst_off8 = pc.p_off8, chans = pc.c,           \
             src_h = pc.h, src_w = pc.w, hpad = pc.hp, wpad = pc.wp, padw = pc.pad,            \
             dst_sncb = pc.p_sncb;                                                          \
  const float inv_wp = pc.inv_wp
// VEC4: unit `r` of the plane (see VEC4 above).
void pack_units(uint n, uint cb, uint r) {
  READ_PC();
  const uint w4 = src_w / 4u, upr = wpad - 3u * w4;
  if (r >= hpad * upr) return;
  const uint u = div_small(r, upr, inv_wp);
  const uint k = r - u * upr;
  const bool group = k >= padw && k < padw + w4;
  // First destination pixel: k (left border), pad + 4 g (a group), k + 3 w / 4 (right).
  const uint v = k < padw ? k : group ? padw + 4u * (k - padw) : k + 3u * w4;
  const int t = int(u) - int(padw);
  const bool rows = t >= 0 && t < int(src_h);
  const uint dst = dst_off8 + (n * dst_sncb + cb) * hpad * wpad + u * wpad + v;
  if (group) {
    // Source texel of channel ch: (s_off + n s_ns + ch s_cs + t w + 4 g) / 4 (all multiples of 4).
    const uint px4 = rows ? (uint(t) * src_w) / 4u + (k - padw) : 0u;
    vec4 val[8];
    [[unroll]] for (int c = 0; c < 8; ++c) {
      const uint ch = cb * 8u + uint(c);
      const bool ok = rows && ch < chans;
      const uint chk = ok ? ch : 0u;
      vec4 x = FETCH4(S, ok ? (src_off + n * src_ns + chk * src_cs) / 4u + px4 : 0u);
      if (LRELU_GRAD) {
        const vec4 y =
            FETCH4(Yf, ok ? (yf_off + n * yf_ns + chk * yf_cs) / 4u + px4 : 0u);
        [[unroll]] for (int j = 0; j < 4; ++j) x[j] *= lrelu_grad_from_output(y[j]);
      }
      val[c] = ok ? x : vec4(0.0);
    }
    [[unroll]] for (int j = 0; j < 4; ++j) {
      u64vec4 q;
      [[unroll]] for (int h = 0; h < 4; ++h)
        q[h] = packUint2x32(uvec2(floatBitsToUint(val[2 * h][j]), floatBitsToUint(val[2 * h + 1][j])));
      Pk[dst + uint(j)] = q;
    }
  } else {
    Pk[dst] = u64vec4(0ul);
  }
}

void main() {
  READ_PC();
  const uint plane = hpad * wpad;
  uint n, cb, r;
  if (FLAT) {
    const uint units = VEC4 ? hpad * (wpad - 3u * (src_w / 4u)) : plane;
    const uint e = gl_WorkGroupID.x * 64u + gl_LocalInvocationID.x;
    if (e >= pc.flat_total) return;
    const uint nc = div_small(e, units, pc.inv_units);
    r = e - nc * units;
    n = div_small(nc, pc.ncb, pc.inv_ncb);
    cb = nc - n * pc.ncb;
  } else {
    const uint nc = gl_WorkGroupID.y;
    n = nc / pc.ncb;
    cb = nc - n * pc.ncb;
    r = gl_WorkGroupID.x * 64u + gl_LocalInvocationID.x;
  }
  if (VEC4) {
    pack_units(n, cb, r);
    return;
  }
  if (r >= plane) return;
  const uint u = div_small(r, wpad, inv_wp);
  const uint v = r - u * wpad;
  const int t = int(u) - int(padw), s = int(v) - int(padw);
  const int ts = UP == 1 ? t : t / UP, ss = UP == 1 ? s : s / UP;
  const bool inside = t >= 0 && s >= 0 && (UP == 1 || (t % UP == 0 && s % UP == 0)) &&
                      ts < int(src_h) && ss < int(src_w);
  const uint px = inside ? uint(ts) * src_w + uint(ss) : 0u;
  float val[8];
  [[unroll]] for (int c = 0; c < 8; ++c) {
    const uint ch = cb * 8u + uint(c);
    const bool ok = inside && ch < chans;
    const uint chk = ok ? ch : 0u;
    float x = FETCH1(S, ok ? src_off + n * src_ns + chk * src_cs + px : 0u);
    if (LRELU_GRAD)
      x *= lrelu_grad_from_output(
          FETCH1(Yf, ok ? yf_off + n * yf_ns + chk * yf_cs + px : 0u));
    val[c] = ok ? x : 0.0;
  }
  u64vec4 q;
  [[unroll]] for (int k = 0; k < 4; ++k)
    q[k] = packUint2x32(uvec2(floatBitsToUint(val[2 * k]), floatBitsToUint(val[2 * k + 1])));
  Pk[dst_off8 + (n * dst_sncb + cb) * plane + r] = q;
}

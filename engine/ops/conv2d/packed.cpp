// The packed conv: input and weight packing (conv2d_pack_input.comp, conv2d_pack_weights.comp)
// and the conv kernel (conv2d_conv.comp), over slices of the batch and chunks of channels.
#include <fmt/format.h>

#include <algorithm>
#include <utility>
#include <vector>

#include "engine/ops/conv2d/internal.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops::conv2d_detail {

// conv2d_pack_input.comp: src (times LReLU'(yact) when yact is given) into dst.
// dst holds p_sncb channel blocks a sample (0: ncb); the ncb packed go to its first blocks.
void pack_input(Recorder& rec, const Tensor& src, const Tensor& yact, const Tensor& dst, int n,
                int c, int h, int w, uint32_t ncb, uint32_t hp, uint32_t wp, int pad, int up,
                const Conv2dTuning& t, uint32_t p_sncb) {
  Context& ctx = rec.context();
  const bool lg = yact.defined();
  const Tensor& yy = lg ? yact : src;
  auto vs = view_pc(ctx, src), vy = view_pc(ctx, yy);
  require(uint64_t(hp) * wp < (1u << 24), "conv2d", "padded plane too large for the packing");
  // Rows of 4-pixel texels where every source offset is a whole texel (the shader's VEC4).
  auto texels4 = [](const ViewPC& v) { return v.off % 4 == 0 && v.cs % 4 == 0 && v.ns % 4 == 0; };
  const bool vec4 =
      t.pack_vec4 && up == 1 && w % 4 == 0 && wp >= uint32_t(pad + w) && texels4(vs) && texels4(vy);
  const uint32_t units = vec4 ? wp - 3 * uint32_t(w / 4) : wp;  // invocations a padded row
  // Planes of fewer than 4 workgroups' units in one flat range (the small levels).
  const uint64_t plane_units = uint64_t(hp) * units, total = plane_units * uint32_t(n) * ncb;
  const bool flat = t.pack_flat && plane_units < 256 && total < (1u << 22);
  struct {
    uint32_t s_off, s_cs, s_ns, y_off, y_cs, y_ns, p_off8;
    uint32_t c, h, w, ncb, hp, wp, pad;
    float inv_wp;
    uint32_t p_sncb, flat_total;
    float inv_units, inv_ncb;
  } pc{vs.off,
       vs.cs,
       vs.ns,
       vy.off,
       vy.cs,
       vy.ns,
       bind_offset(ctx, dst) / 8,
       uint32_t(c),
       uint32_t(h),
       uint32_t(w),
       ncb,
       hp,
       wp,
       uint32_t(pad),
       1.0f / float(units),
       p_sncb ? p_sncb : ncb,
       uint32_t(total),
       1.0f / float(plane_units),
       1.0f / float(ncb)};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_pack_input"], 3,
                                      {up, lg ? 1 : 0, vec4 ? 1 : 0, flat ? 1 : 0}, 0b011);
  const std::initializer_list<Access> io = {vec4 ? in_texels4(src) : in_texels(src),
                                            vec4 ? in_texels4(yy) : in_texels(yy), out(dst)};
  // FLAT: all planes' units in one range; else workgroups of a plane's units x planes.
  if (flat)
    rec.dispatch(k, io, pc, groups(total, 64));
  else
    rec.dispatch(k, io, pc, groups(plane_units, 64), uint32_t(n) * ncb);
}

// Carves 32-byte aligned regions of the given float counts out of a scratch tensor.
std::vector<Tensor> carve(Context& ctx, const char* op, const Tensor& scratch,
                          std::initializer_list<size_t> floats) {
  size_t need = kSlack;
  for (size_t f : floats) need += align4(f) + 8;
  require(scratch.defined() && scratch.contiguous() && size_t(scratch.numel()) >= need, op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  const uint64_t a = std::max<uint64_t>(32, ctx.limits().minStorageBufferOffsetAlignment);
  const uint64_t end = scratch.offset() + 4 * uint64_t(scratch.numel());
  uint64_t at = scratch.offset();
  std::vector<Tensor> out;
  for (size_t f : floats) {
    at = (at + a - 1) / a * a;
    require(at + 4 * f <= end, op, "scratch too small for the alignment of its regions");
    out.emplace_back(scratch.buffer(), at, Shape{1, 1, 1, int(std::max<size_t>(f, 1))});
    at += 4 * align4(f);
  }
  return out;
}

// The channel blocks a sample of a packed view holds (its sample stride in blocks).
uint32_t sample_blocks(const Tensor& packed) {
  return uint32_t(packed.nstride() / (size_t(packed.h()) * packed.w()));
}

namespace {

// Packs w (transposed or not), packs src (times LReLU'(yact) when given), runs the conv.
// With `prepacked` (src already packed in g's layout) only the weights are packed.
void run_packed_slice(Recorder& rec, const char* op, const Packed& g, const Tensor& src,
                      const Tensor& yact, const Tensor& w, bool transpose, const Tensor& bias,
                      const Tensor& dst, bool lrelu, bool accumulate, const Tensor& scratch,
                      bool pack_weights, const Tensor& prepacked, const Conv2dTuning& t) {
  Context& ctx = rec.context();
  const bool pre = prepacked.defined();
  auto regions = carve(ctx, op, scratch, {g.weight_floats(), pre ? 0 : g.input_floats()});
  Tensor pw = regions[0];
  const Tensor& px = pre ? prepacked : regions[1];
  if (t.share_packed_weights) {
    // One packing of w in this layout serves every later conv of the recording until w
    // is written (the shared decoder's five levels, forward and grad-input).
    const Derived d =
        rec.derived(w,
                    fmt::format("conv2d_pack_weights:{}:{}:{}:{}:{}:{}:{}:{}", transpose, g.k,
                                g.src_k, g.M, g.ncb, g.nob, g.cin, g.cout),
                    g.weight_floats());
    pw = d.tensor;
    pack_weights = d.fresh;
  }
  if (pack_weights) {
    struct {
      uint32_t w_off, p_off8, cout, cin, kk, m, ncb, transpose, src_kk, centre;
    } pc{bind_offset(ctx, w),
         bind_offset(ctx, pw) / 8,
         uint32_t(g.cout),
         uint32_t(g.cin),
         uint32_t(g.k * g.k),
         uint32_t(g.M),
         g.ncb,
         transpose ? 1u : 0u,
         uint32_t(g.src_k * g.src_k),
         uint32_t(g.src_k * g.src_k - 1) / 2};
    const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_pack_weights"], 2, {}, 0b01);
    rec.dispatch(k, {in_texels(w), out(pw)}, pc, groups(uint64_t(g.k) * g.k * g.M * 8, 64), g.ncb,
                 g.nob);
  }
  // Input channels in chunks of g.cbc blocks (each chunk's products accumulate into dst;
  // the bias goes with the first, the LReLU with the last), output channels in chunks
  // whose view of dst fits a binding.
  const bool hb = bias.defined();
  const Tensor& bb = hb ? bias : pw;
  const int C = 8 * g.M;
  const int fit = channels_fitting(ctx, dst);
  const uint32_t obc = fit >= dst.c() ? g.nob : uint32_t(std::max(1, fit / C));
  // Workgroups of one subgroup's slots (the lanes: 16 needs an even M or M = 1), on a 2-D
  // grid when one row of workgroups would pass the limit.
  const int lanes = t.lanes == 16 && (g.M == 1 || g.M % 2 == 0) ? 16 : 8;
  const uint32_t slots = uint32_t(g.n) * g.nby * g.n_inv;
  const GridXY grid = grid_xy(groups(slots, uint32_t(lanes)), t);
  for (uint32_t cb0 = 0; cb0 < g.ncb; cb0 += g.cbc) {
    const uint32_t nc = std::min(g.cbc, g.ncb - cb0);
    const int c0 = int(cb0) * 8, cc = std::min(int(nc) * 8, g.cin - c0);
    const bool first = cb0 == 0, last = cb0 + nc == g.ncb;
    if (!pre)
      pack_input(rec, src.channels(c0, cc), yact.defined() ? yact.channels(c0, cc) : yact, px, g.n,
                 cc, g.src_h, g.src_w, nc, g.hp, g.wp, g.pad, g.up, t);
    for (uint32_t ob0 = 0; ob0 < g.nob; ob0 += obc) {
      const uint32_t nb = std::min(obc, g.nob - ob0);
      const int o0 = int(ob0) * C, oc = std::min(int(nb) * C, g.cout - o0);
      const Tensor d = dst.channels(o0, oc);
      auto vo = view_pc(ctx, d);
      // The shader's ACCUM, NCH (a lone output block's channels) and CU (a lone input block's).
      const int acc = accumulate || !first ? 1 : 0;
      // (32 and 8: all, the shader's defaults, so full blocks share one pipeline).
      const bool part = t.partial_blocks;
      const int nch = part && nb == 1 && oc < C ? oc : 32, cu = part && nc == 1 && cc < 8 ? cc : 8;
      // The shader's DIL: 0 reads the dilation from the push constants (every rate of a
      // 3x3 stride-1 conv on one pipeline, rate 1 too with dil_shared_rate1).
      const bool shared_dil =
          t.dil_shared && (g.dil > 1 || (t.dil_shared_rate1 && g.k == 3 && g.stride == 1));
      const int spec_dil = shared_dil ? 0 : g.dil;
      // The shader's VEC4_STORE: a lane's 4 pixels of a row consecutive and 4-aligned in Y.
      const bool v4 = t.conv_vec4_store && g.P == 4 && (g.stride == 2 || spec_dil == 1) &&
                      g.wo % 4 == 0 && vo.off % 4 == 0 && vo.cs % 4 == 0 && vo.ns % 4 == 0;
      const Kernel& k = ctx.kernels().get(
          engine_shaders()["conv2d_conv"], 6,
          {g.k, g.stride, spec_dil, g.P, g.M, g.R, acc, nch, cu, v4 ? 1 : 0, lanes}, 0b110111);
      struct {
        uint32_t xp_off8, wp_off8, b_off, y_off, y_cs, y_ns;
        uint32_t ncb, w_ncb, cb0, ob0, hp, wp, cout, ho, wo, nby;
        uint32_t has_bias, lrelu, x_sncb, n_inv, slots, dil;
      } pc{bind_offset(ctx, px) / 8,
           bind_offset(ctx, pw) / 8,
           bind_offset(ctx, bb),
           vo.off,
           vo.cs,
           vo.ns,
           nc,
           g.ncb,
           cb0,
           ob0,
           g.hp,
           g.wp,
           uint32_t(oc),
           uint32_t(g.ho),
           uint32_t(g.wo),
           g.nby,
           hb && first ? 1u : 0u,
           lrelu && last ? 1u : 0u,
           pre ? sample_blocks(px) : nc,
           g.n_inv,
           slots,
           uint32_t(g.dil)};
      // Bindings 4 and 5: d as texels where ACCUM reads them (RGBA32F with VEC4_STORE, else
      // R32F), the packed weights where the shader does not read them.
      rec.dispatch(
          k,
          {in_texels4(px), in_texels4(pw), in_texels(bb), out(d),
           acc && v4 ? in_texels4(d) : in_texels4(pw), acc && !v4 ? in_texels(d) : in_texels(pw)},
          pc, grid.x, grid.y, nb);
    }
  }
}

}  // namespace

// Runs a packed conv over the batch in slices of g.n samples (the packed input of a slice
// stays under t.max_packed_bytes, so every binding fits maxStorageBufferRange); the scratch
// regions are reused by each slice (the recorder orders the reuse).
void run_packed(Recorder& rec, const char* op, const Packed& g, const Tensor& src,
                const Tensor& yact, const Tensor& w, bool transpose, const Tensor& bias,
                const Tensor& dst, bool lrelu, bool accumulate, const Tensor& scratch,
                const Conv2dTuning& t, const Tensor& prepacked) {
  const int n = src.n();
  // The output's binding must fit maxStorageBufferRange too (a channel view of a wide
  // concat tensor spans the whole tensor per sample).
  const int step = std::min(g.n, samples_fitting(rec.context(), dst));
  for (int n0 = 0; n0 < n; n0 += step) {
    const int cnt = std::min(step, n - n0);
    Packed gs = g;
    gs.n = cnt;
    run_packed_slice(rec, op, gs, src.batch(n0, cnt), yact.defined() ? yact.batch(n0, cnt) : yact,
                     w, transpose, bias, dst.batch(n0, cnt), lrelu, accumulate, scratch, n0 == 0,
                     prepacked.defined() ? prepacked.batch(n0, cnt) : prepacked, t);
  }
}

}  // namespace occ::ops::conv2d_detail

// conv2d's weight gradient: the packed kernel (conv2d_grad_weight.comp: per-chunk partial
// sums, then a fixed-order sum; deterministic, no atomics) with its plan, the plain
// fallback, and conv2d_backward, which lets grad-weight read grad-input's packed dy.
#include <fmt/format.h>

#include <algorithm>

#include "engine/ops/conv2d/internal.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {

using namespace conv2d_detail;

namespace {

// The blocked weight gradient (conv2d_grad_weight.comp): x packed as for the forward, g
// packed unpadded, and per-chunk partial sums of every weight and bias entry.
struct GradWeightPlan {
  Packed x;  // geometry of the packed x for one slice of x.n samples (its P is the shader's)
  uint32_t ncb_g, wpg, segs, rows_per_chunk, entries;
  bool flat;                  // the shader's FLAT (slots in one flat range), else row by row
  int batch;                  // the whole batch
  uint32_t chunks_per_slice;  // chunks of a full slice (x.n samples)
  uint32_t chunks;            // over the whole batch
  size_t g_floats() const { return size_t(x.n) * ncb_g * x.ho * wpg * 8; }
  size_t partial_floats() const { return size_t(chunks) * entries; }
};

// Whether grad-weight can read a mirror of x: its packed x has the mirror's columns (the
// same P) and no more rows. (OCCFLOW_CONV_GW_P may differ from the forward's P.)
bool grad_weight_reads_mirror(const Shape& xs, int cout, const Conv2dParams& p,
                              const Conv2dTuning& t);

// Whether grad-weight's workgroups take every kernel row (the shader's ALL_ROWS: 3x3 stride
// 1 after the 1x1 reduction; t.gw_all_rows).
bool gw_all_rows(const Conv2dParams& ep, const Conv2dTuning& t) {
  return t.gw_all_rows && ep.k == 3 && ep.stride == 1;
}
// The rows a stack holds where a lane's slots are stacked rows (the shader's STACKED:
// all kernel rows, dilation 1, output height ho a multiple of the slots), else 0. Chunks
// then hold whole stacks.
uint32_t gw_stack_rows(const Conv2dParams& ep, int ho, const Conv2dTuning& t) {
  const int q = t.gw_pieces;
  return t.gw_stacked && q > 1 && gw_all_rows(ep, t) && ep.dilation == 1 && ho % q == 0
             ? uint32_t(q)
             : 0u;
}

// mirror: x is read from a mirror (not packed, so not counted in the budget).
GradWeightPlan grad_weight_plan(const Shape& xs, int cout, const Conv2dParams& p0,
                                const Conv2dTuning& t, bool mirror = false) {
  const Conv2dParams p = effective(xs, p0);
  GradWeightPlan g{};
  const int P = t.gw_p, ho = p.out_size(xs.h), wo = p.out_size(xs.w);
  const int lanes = t.lanes;
  g.x =
      plan(p.k, p.stride, p.dilation, 1, 1, xs.c, xs.h, xs.w, cout, ho, wo, P, 1, 1, false, lanes);
  g.segs = g.x.gx;
  // Flat slots where the row-by-row loop would leave a quarter or more of the lanes idle;
  // with q > 1 slots a lane an iteration always (each loaded sum takes q times the products).
  g.flat = (t.gw_pieces > 1 || 4 * g.x.n_inv <= 3 * uint32_t(lanes) * g.segs) &&
           uint64_t(xs.n) * ho < (1u << 24);
  // The row loop's lanes read column blocks up to segs * lanes - 1: x and g that wide.
  if (!g.flat)
    g.x =
        plan(p.k, p.stride, p.dilation, 1, 1, xs.c, xs.h, xs.w, cout, ho, wo, P, 1, 1, true, lanes);
  const int last = g.flat ? int(g.x.n_inv) - 1 : int(g.segs) * lanes - 1, d = p.dilation;
  const int max_ox = p.stride == 1 ? (last / d) * P * d + last % d + (P - 1) * d : last * P + P - 1;
  g.wpg = uint32_t(max_ox + 1);
  g.ncb_g = uint32_t((cout + 7) / 8);
  // x in channel chunks when one sample's packed x would take more than half the packing
  // budget (the other half is for g).
  if (mirror)  // x read from the mirror, every channel block at once (cbc stays ncb)
    g.x.n = slice_n(xs.n, g.g_floats(), t.max_packed_bytes);
  else if (!chunk_channel_blocks(g.x, t.max_packed_bytes / 2))
    g.x.n = slice_n(xs.n, g.x.input_floats() + g.g_floats(), t.max_packed_bytes);
  g.batch = xs.n;
  g.entries = uint32_t(cout) * xs.c * p.k * p.k + uint32_t(cout);
  // As few chunks as keep >= 64 workgroups busy (each chunk's partials cost the reduction
  // a pass over every entry), with at most 16,384 loop iterations an invocation (under
  // lavapipe's 65,535). Chunks never straddle slices. Longer chunks where the partial sums
  // (chunks x entries) would not fit one binding (a storage binding of 128 MiB is Vulkan's
  // guaranteed minimum).
  auto chunks_of = [&](int cnt) {
    return (uint32_t(cnt * g.x.ho) + g.rows_per_chunk - 1) / g.rows_per_chunk;
  };
  auto all_chunks = [&] {
    uint32_t c = 0;
    for (int n0 = 0; n0 < xs.n; n0 += g.x.n) c += chunks_of(std::min(g.x.n, xs.n - n0));
    return c;
  };
  constexpr uint64_t kPartialBytes = (128ull << 20) - 256;
  // (Counted as kernel rows: a workgroup that takes all 3 rows is 3 rows' work, so the
  // chunking is the same either way.)
  const uint32_t wg_per_chunk = g.ncb_g * g.x.cbc * uint32_t(g.x.k);
  const uint32_t slice_rows = uint32_t(g.x.n * g.x.ho),
                 want = (64 + wg_per_chunk - 1) / wg_per_chunk;
  g.rows_per_chunk = std::max(1u, std::min((slice_rows + want - 1) / want, 16384 / g.segs));
  // But each workgroup kMinIterations loop iterations at least: chunks shorter than that
  // (the small levels' convs: 16 rows of 2 x 2 a conv) leave lanes idle and add partial
  // sums and a reduction dispatch for work that one pass does.
  constexpr uint32_t kMinIterations = 4;
  const uint32_t min_rows =
      g.flat ? (kMinIterations * uint32_t(lanes * t.gw_pieces) + g.x.n_inv - 1) / g.x.n_inv
             : (kMinIterations + g.segs - 1) / g.segs;
  g.rows_per_chunk = std::max(g.rows_per_chunk, std::min(min_rows, slice_rows));
  if (const uint32_t q = gw_stack_rows(p, g.x.ho, t))  // whole stacks a chunk
    g.rows_per_chunk = (g.rows_per_chunk + q - 1) / q * q;
  while (4ull * all_chunks() * g.entries > kPartialBytes &&
         g.rows_per_chunk < uint32_t(xs.n * g.x.ho))
    g.rows_per_chunk *= 2;
  g.chunks_per_slice = chunks_of(g.x.n);
  g.chunks = all_chunks();
  return g;
}

bool grad_weight_reads_mirror(const Shape& xs, int cout, const Conv2dParams& p,
                              const Conv2dTuning& t) {
  const Packed m = mirror_plan(xs, cout, p, t), gx = grad_weight_plan(xs, cout, p, t, true).x;
  return m.wp == gx.wp && m.hp >= gx.hp;
}

}  // namespace

size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                         const Conv2dTuning& t, bool mirror) {
  Shape ys = out_shape(x_shape, cout, p);
  size_t entries = size_t(cout) * x_shape.c * p.k * p.k + cout;
  mirror = mirror && grad_weight_reads_mirror(x_shape, cout, p, t);
  GradWeightPlan g = grad_weight_plan(x_shape, cout, p, t, mirror);
  size_t blocked = (mirror ? 0 : align4(g.x.input_floats())) + align4(g.g_floats()) +
                   align4(g.partial_floats()) + 3 * 8 + kSlack;
  return std::max(entries * n_chunks(ys), blocked);
}

namespace {

// dy * LReLU'(y) as grad-input packed it (stride 1: zero-padded by `pad`, hp x wp planes,
// the whole batch), which grad-weight reads instead of packing it again.
struct SharedDy {
  Tensor packed;
  uint32_t hp, wp, pad;
};

// The blocked kernels' weight gradient (conv2d_grad_weight.comp + the fixed-order sum).
void grad_weight_blocked(Recorder& rec, const char* op, const Tensor& dy, const Tensor& y,
                         const Tensor& x, const Tensor& dw, const Tensor& db, const Conv2dParams& p,
                         bool accumulate, const Tensor& scratch, const Tensor& mirror,
                         bool use_mirror, const SharedDy* shared, const Conv2dTuning& t) {
  Context& ctx = rec.context();
  const int cout = dw.n();
  const Shape ys = out_shape(x.shape(), cout, p);
  GradWeightPlan g = grad_weight_plan(x.shape(), cout, p, t, use_mirror);
  const Conv2dParams ep = effective(x.shape(), p);
  if (use_mirror) check_mirror(op, mirror, mirror_plan(x.shape(), cout, p, t));
  auto r =
      carve(ctx, op, scratch,
            {use_mirror ? 0 : g.x.input_floats(), shared ? 0 : g.g_floats(), g.partial_floats()});
  const Tensor &pg = shared ? shared->packed : r[1], &part = r[2];
  // g's planes: unpadded (ho x wpg), or grad-input's zero-padded ones (read from (pad, pad)).
  const uint32_t g_hp = shared ? shared->hp : uint32_t(ys.h), g_wp = shared ? shared->wp : g.wpg;
  const uint32_t g_pad = shared ? shared->pad : 0;
  const int q = t.gw_pieces;
  const bool flat = g.flat;
  // One chunk in all (and no 1x1 reduction): the kernel writes dw and db itself.
  const bool direct = g.chunks == 1 && ep.k == p.k;
  const bool all_rows = gw_all_rows(ep, t);
  // The shader's STACKED: a lane's q slots are rows oy .. oy + q - 1 of the same columns
  // (they share x rows); each stack lies in one image and one chunk (the plan made chunks
  // of whole stacks).
  const uint32_t stack = gw_stack_rows(ep, ys.h, t);
  const bool stacked = flat && stack != 0 && g.rows_per_chunk % stack == 0;
  // The shader's NO / NI: the channels of a lone output / input block (8: all).
  const int no = std::min(cout, 8), ni = std::min(x.c(), 8);
  // The shader's OB: output blocks a workgroup (2 where there are two or more).
  const uint32_t ob = t.grad_weight_blocks() == 2 && g.ncb_g >= 2 ? 2 : 1;
  const Kernel& k1 =
      ctx.kernels().get(engine_shaders()["conv2d_grad_weight"], 6,
                        {ep.k, ep.stride, ep.dilation, g.x.P, flat ? 1 : 0, direct ? 1 : 0,
                         flat ? q : 1, no, ni, all_rows ? 1 : 0, stacked ? 1 : 0, t.lanes, int(ob)},
                        0b110011);
  uint32_t chunk0 = 0;
  for (int n0 = 0; n0 < x.n(); n0 += g.x.n) {
    const int cnt = std::min(g.x.n, x.n() - n0);
    if (!shared)
      pack_input(rec, dy.batch(n0, cnt), p.lrelu ? y.batch(n0, cnt) : Tensor{}, pg, cnt, cout, ys.h,
                 ys.w, g.ncb_g, uint32_t(ys.h), g.wpg, 0, 1, t);
    const uint32_t g_off8 =
        (shared ? uint32_t(n0) * g.ncb_g * g_hp * g_wp : 0u) + g_pad * g_wp + g_pad;
    const uint32_t rows = uint32_t(cnt * ys.h);
    const uint32_t chunks = (rows + g.rows_per_chunk - 1) / g.rows_per_chunk;
    // x in chunks of g.x.cbc channel blocks: each writes its own input channels' entries.
    for (uint32_t cb0 = 0; cb0 < g.x.ncb; cb0 += g.x.cbc) {
      const uint32_t nc = std::min(g.x.cbc, g.x.ncb - cb0);
      const int c0 = int(cb0) * 8, cc = std::min(int(nc) * 8, x.c() - c0);
      const Tensor px = use_mirror ? mirror.batch(n0, cnt) : r[0];
      if (!use_mirror)
        pack_input(rec, x.batch(n0, cnt).channels(c0, cc), Tensor{}, px, cnt, cc, x.h(), x.w(), nc,
                   g.x.hp, g.x.wp, ep.pad(), 1, t);
      struct {
        uint32_t xp_off8, gp_off8, part_off;
        uint32_t ncb_x, cb0, hp, wp, ncb_g, ho, wpg, wo;
        uint32_t cin, cout, rows_per_chunk, total_rows, segs, n_entries, n_w;
        uint32_t x_sncb, g_hp, n_inv;
        float inv_ninv, inv_ho;
        uint32_t accumulate, db_off;
      } pc{bind_offset(ctx, px) / 8,
           bind_offset(ctx, pg) / 8 + g_off8,
           direct ? bind_offset(ctx, dw) : bind_offset(ctx, part) + chunk0 * g.entries,
           nc,
           cb0,
           use_mirror ? uint32_t(mirror.h()) : g.x.hp,
           g.x.wp,
           g.ncb_g,
           uint32_t(ys.h),
           g_wp,
           uint32_t(ys.w),
           uint32_t(x.c()),
           uint32_t(cout),
           g.rows_per_chunk,
           rows,
           g.segs,
           g.entries,
           g.entries - uint32_t(cout),
           use_mirror ? sample_blocks(px) : nc,
           g_hp,
           g.x.n_inv,
           1.0f / float(g.x.n_inv),
           1.0f / float(ys.h),
           accumulate ? 1u : 0u,
           bind_offset(ctx, db)};
      // Bindings 4 and 5: dW and dB as texels where DIRECT accumulates into them (else dB,
      // unread: a small binding that never needs the storage variant).
      const bool reads = direct && accumulate;
      rec.dispatch(k1,
                   {in_texels4(px), in_texels4(pg), out(direct ? dw : part), out(db),
                    in_texels(reads ? dw : db), in_texels(db)},
                   pc, chunks, (g.ncb_g + ob - 1) / ob * nc, all_rows ? 1u : uint32_t(ep.k));
    }
    chunk0 += chunks;
  }
  if (!direct)
    reduce_partials(rec, part, dw, db, g.entries - uint32_t(cout), g.entries, g.chunks, accumulate,
                    uint32_t(p.k * p.k / (ep.k * ep.k)));
}

void check_grad_weight(const char* op, const Tensor& dy, const Tensor& y, const Tensor& x,
                       const Tensor& dw, const Tensor& db, const Conv2dParams& p) {
  check_params(op, p);
  const int cout = dw.n();
  check_weights(op, dw, db, x.c(), cout, p);
  require(db.defined(), op, "bias gradient required");
  Shape ys = out_shape(x.shape(), cout, p);
  require(dy.shape() == ys, op,
          fmt::format("output gradient {} != expected {} for input {}", dy.shape().str(), ys.str(),
                      x.shape().str()));
  require(!p.lrelu || y.shape() == ys, op, "forward output y required for the fused LReLU");
}

bool reads_mirror(Context& ctx, const Tensor& mirror, const Shape& xs, int cout,
                  const Conv2dParams& p, const Conv2dTuning& t) {
  return mirror.defined() && grad_weight_reads_mirror(xs, cout, p, t) &&
         conv2d_mirror_shape(ctx, xs, p, t).has_value();
}

// Whether conv2d_backward's geometry lets grad-weight read grad-input's packing of dy:
// stride 1 (after a 1x1 reduction), the whole batch packed in one piece, rows as wide as
// grad-weight's g rows plus the padding (then grad-input's planes are grad-weight's,
// zero-padded by `pad` on every side; grad-input's tile may be 2 x 4 where grad-weight
// takes 2 pixels a lane).
bool shares_dy_geometry(const Shape& xs, int cout, const Conv2dParams& p, const Conv2dTuning& t) {
  if (effective(xs, p).stride != 1) return false;
  const Packed gi = grad_input_plan(xs, cout, p, t);
  const GradWeightPlan gw = grad_weight_plan(xs, cout, p, t);
  return gi.n == xs.n && gi.cbc == gi.ncb && gi.wp == gw.wpg + 2 * uint32_t(gi.pad) &&
         gi.hp >= uint32_t(gi.ho + 2 * gi.pad);
}

// Scratch floats of grad-input's part of conv2d_backward's scratch (rounded to 256 bytes).
size_t backward_input_part(const Shape& xs, int cout, const Conv2dParams& p,
                           const Conv2dTuning& t) {
  return (conv2d_grad_input_scratch_floats(xs, cout, p, t) + 63) / 64 * 64;
}

}  // namespace

void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p,
                        const Conv2dTuning& t, bool accumulate, const Tensor& scratch,
                        const Tensor& mirror) {
  const char* op = "conv2d_grad_weight";
  check_grad_weight(op, dy, y, x, dw, db, p);
  const int cout = dw.n();
  const bool use_mirror = reads_mirror(rec.context(), mirror, x.shape(), cout, p, t);
  size_t need = conv2d_grad_weight_scratch_floats(x.shape(), cout, p, t, use_mirror);
  require(scratch.defined() && size_t(scratch.numel()) >= need && scratch.contiguous(), op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  rec.add_flops(pass_flops(x.shape(), cout, p));
  if (t.packed) {
    grad_weight_blocked(rec, op, dy, y, x, dw, db, p, accumulate, scratch, mirror, use_mirror,
                        nullptr, t);
    return;
  }
  naive_grad_weight(rec, dy, y, x, dw, db, p, accumulate, scratch);
}

size_t conv2d_backward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                      const Conv2dTuning& t, bool mirror) {
  const size_t gw = conv2d_grad_weight_scratch_floats(x_shape, cout, p, t, mirror);
  if (!shares_dy_geometry(x_shape, cout, p, t))
    return std::max(conv2d_grad_input_scratch_floats(x_shape, cout, p, t), gw);
  return backward_input_part(x_shape, cout, p, t) + gw;
}

void conv2d_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                     const Tensor& w, const Tensor& dx, const Tensor& dw, const Tensor& db,
                     const Conv2dParams& p, const Conv2dTuning& t, bool accumulate_dx,
                     bool accumulate_w, const Tensor& scratch, const Tensor& mirror) {
  const char* op = "conv2d_backward";
  Context& ctx = rec.context();
  const int cout = w.n();
  const bool shared = dx.defined() && dw.defined() && t.packed &&
                      shares_dy_geometry(x.shape(), cout, p, t) &&
                      samples_fitting(ctx, dx) >= x.n();
  if (!shared) {
    if (dx.defined()) conv2d_grad_input(rec, dy, y, w, dx, p, t, accumulate_dx, scratch);
    if (dw.defined())
      conv2d_grad_weight(rec, dy, y, x, dw, db, p, t, accumulate_w, scratch, mirror);
    return;
  }
  check_grad_input(op, dy, y, w, dx, p);
  check_grad_weight(op, dy, y, x, dw, db, p);
  const bool use_mirror = reads_mirror(ctx, mirror, x.shape(), cout, p, t);
  const size_t need = conv2d_backward_scratch_floats(x.shape(), cout, p, t, use_mirror);
  require(scratch.defined() && scratch.contiguous() && size_t(scratch.numel()) >= need, op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  rec.add_flops(2.0 * pass_flops(x.shape(), cout, p));  // grad-input and grad-weight
  // Grad-input's part of the scratch first (its packed dy stays there for grad-weight).
  const size_t a = backward_input_part(x.shape(), cout, p, t);
  const Tensor sa(scratch.buffer(), scratch.offset(), Shape{1, 1, 1, int(a)});
  const Tensor sb(scratch.buffer(), scratch.offset() + 4 * a,
                  Shape{1, 1, 1, int(size_t(scratch.numel()) - a)});
  const Packed gi = grad_input_plan(x.shape(), cout, p, t);
  run_packed(rec, op, gi, dy, p.lrelu ? y : Tensor{}, w, true, Tensor{}, dx, false, accumulate_dx,
             sa, t);
  const auto regions = carve(ctx, op, sa, {gi.weight_floats(), gi.input_floats()});
  const SharedDy sd{regions[1], gi.hp, gi.wp, uint32_t(gi.pad)};
  grad_weight_blocked(rec, op, dy, y, x, dw, db, p, accumulate_w, sb, mirror, use_mirror, &sd, t);
}

}  // namespace occ::ops

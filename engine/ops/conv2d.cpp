#include "engine/ops/conv2d.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdlib>
#include <utility>
#include <vector>

#include "engine/kernel.h"
#include "engine/ops/op_util.h"

namespace occ::ops {
namespace {

constexpr uint32_t kChunkPx = 4096;  // pixels per plain grad-weight partial sum (< 60,000 loops)
// Scratch floats beyond the packed operands: room to align their two regions.
constexpr size_t kSlack = 2 * 256 / 4;
// Largest packed operand one dispatch binds (maxStorageBufferRange is 128 MiB on lavapipe);
// lowered by conv2d_set_max_packed_bytes in tests.
uint64_t g_max_packed_bytes = 64ull << 20;

void check_params(const char* op, const Conv2dParams& p) {
  require(p.k >= 1 && p.k % 2 == 1, op, fmt::format("kernel size {} must be odd", p.k));
  require(p.stride == 1 || p.stride == 2, op, fmt::format("stride {} must be 1 or 2", p.stride));
  require(p.dilation >= 1, op, fmt::format("dilation {} must be >= 1", p.dilation));
}

void check_weights(const char* op, const Tensor& w, const Tensor& b, int cin, int cout,
                   const Conv2dParams& p) {
  require(w.shape() == Shape{cout, cin, p.k, p.k} && w.contiguous(), op,
          fmt::format("weights {} must be contiguous {}x{}x{}x{}", w.shape().str(), cout, cin, p.k,
                      p.k));
  if (b.defined())
    require(b.numel() == cout && b.contiguous(), op,
            fmt::format("bias {} must hold {} contiguous values", b.shape().str(), cout));
}

Shape out_shape(const Shape& x, int cout, const Conv2dParams& p) {
  return {x.n, cout, p.out_size(x.h), p.out_size(x.w)};
}

// A stride-1 conv whose off-centre taps all land in the zero padding for every output
// pixel (dilation >= both input sides, e.g. the context network's dilation 16 on a 2 x 2
// level) is exactly a 1x1 conv with the centre weights: the packed kernels run that, with
// no padding to pack and k*k times fewer products.
bool reduces_to_1x1(const Shape& x, const Conv2dParams& p) {
  return p.k > 1 && p.stride == 1 && p.dilation >= x.h && p.dilation >= x.w;
}
Conv2dParams effective(const Shape& x, const Conv2dParams& p) {
  return reduces_to_1x1(x, p) ? Conv2dParams{1, 1, 1, p.lrelu} : p;
}

// The nominal multiply-adds of one pass (forward, grad-input or grad-weight: the same
// count), 2 flops each, with the taps a 1x1-reducible conv skips not counted.
double pass_flops(const Shape& x, int cout, const Conv2dParams& p0) {
  const Conv2dParams p = effective(x, p0);
  const double ho = p.out_size(x.h), wo = p.out_size(x.w);
  return 2.0 * x.n * ho * wo * cout * double(x.c) * p.k * p.k;
}

uint32_t n_chunks(const Shape& y) {
  return uint32_t((uint64_t(y.n) * y.hw() + kChunkPx - 1) / kChunkPx);
}

}  // namespace

namespace {

// Whether the device runs conv2d_conv.comp: a workgroup of 8 must be one subgroup with
// shuffles in compute shaders, and 64-bit integers must be enabled (u64vec4 loads).
// Other devices take the plain kernels.
bool blocked_supported(Context& ctx) {
  VkPhysicalDeviceSubgroupProperties sg{};
  sg.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES;
  VkPhysicalDeviceProperties2 pr{};
  pr.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  pr.pNext = &sg;
  vkGetPhysicalDeviceProperties2(ctx.physical(), &pr);
  return ctx.shader_int64() && sg.subgroupSize >= 8 &&
         (sg.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) &&
         (sg.supportedOperations & VK_SUBGROUP_FEATURE_SHUFFLE_BIT);
}

int env_int(const char* name, int def) {
  const char* e = std::getenv(name);
  return e && *e ? std::atoi(e) : def;
}

// Geometry of one packed conv (conv2d_conv.comp): a stride-`stride` conv of a `cin`-channel
// input (its source `up`-upsampled, zero-padded by `pad`) to `cout` channels of ho x wo.
struct Packed {
  int k, stride, dil, pad, up, P, M, R;
  int src_k;  // the weights' kernel size: k, or > k when only the centre tap is packed
  int n, cin, src_h, src_w, cout, ho, wo;
  uint32_t ncb, nob, hp, wp, gx, nby;  // nby: row blocks (of R rows) an image
  uint32_t n_inv;  // column blocks (invocations) a row; gx = n_inv / 8 rounded up
  // Channel blocks packed at a time: ncb, or fewer when one sample's packed input would
  // pass g_max_packed_bytes (the partial sums of the chunks accumulate in the output).
  uint32_t cbc;
  size_t weight_floats() const { return size_t(nob) * ncb * k * k * M * 8 * 8; }
  size_t input_floats() const { return size_t(n) * cbc * hp * wp * 8; }
  size_t floats() const { return weight_floats() + input_floats(); }
};

// Columns: the conv kernel's slots enumerate (image, row block, column block) in one flat
// range, so no invocation reads past column block n_inv - 1 of a row and the padded width
// covers just those (`lane_rows`: as many as the 8 lanes of row-by-row workgroups, gx * 8
// blocks, for grad-weight's row loop).
Packed plan(int k, int stride, int dil, int up, int n, int cin, int src_h, int src_w, int cout,
            int ho, int wo, int P, int M, int R = 1, bool lane_rows = false) {
  Packed g{};
  g.k = k;
  g.src_k = k;
  g.stride = stride;
  g.dil = dil;
  g.pad = dil * (k - 1) / 2;
  g.up = up;
  g.P = P;
  g.M = M;
  g.n = n;
  g.cin = cin;
  g.src_h = src_h;
  g.src_w = src_w;
  g.cout = cout;
  g.ho = ho;
  g.wo = wo;
  g.ncb = uint32_t((cin + 7) / 8);
  g.cbc = g.ncb;
  g.nob = uint32_t((cout + 8 * g.M - 1) / (8 * g.M));
  // Invocations a row (as the shader maps them), rounded up to whole subgroups.
  int n_inv = stride == 1 ? (wo + P * dil - 1) / (P * dil) * dil : (wo + P - 1) / P;
  g.n_inv = uint32_t(n_inv);
  g.gx = uint32_t((n_inv + 7) / 8);
  const int last = lane_rows ? int(g.gx) * 8 - 1 : n_inv - 1;
  int max_col;
  if (stride == 1)
    max_col = (last / dil) * P * dil + last % dil + (P - 1 + k - 1) * dil;
  else
    max_col = stride * (last * P + P - 1) + (k - 1) * dil;
  g.wp = uint32_t(max_col + 1);
  // Rows are blocked like columns (R rows an invocation, spaced by dil for stride 1); no
  // more rows than a column of outputs has at that spacing (a dilation near the image
  // height, or a 2-row map, would otherwise compute rows past the end).
  R = std::min(R, std::max(1, stride == 1 ? (ho + dil - 1) / dil : ho));
  g.R = R;
  g.nby = uint32_t(stride == 1 ? (ho + R * dil - 1) / (R * dil) * dil : (ho + R - 1) / R);
  const int lastb = int(g.nby) - 1;
  const int max_oy =
      stride == 1 ? (lastb / dil) * R * dil + lastb % dil + (R - 1) * dil : lastb * R + R - 1;
  g.hp = uint32_t(max_oy * stride + (k - 1) * dil + 1);
  return g;
}

struct GridXY {
  uint32_t x, y;
};
// Workgroups one grid row may hold (maxComputeWorkGroupCount[0] is 65,535 at least);
// lowered by conv2d_set_max_grid_x in tests.
uint32_t g_max_grid_x = 65535;
// Slots a grad-weight lane takes an iteration (conv2d_set_grad_weight_pieces). Measured on
// lavapipe: 2 is 10-20% faster than 1 and than 3 or 4. OCCFLOW_CONV_GW_Q overrides it.
int g_gw_pieces = std::clamp(env_int("OCCFLOW_CONV_GW_Q", 2), 1, 4);

// Whether the input packing reads rows of 4-pixel texels where the offsets allow
// (conv2d_set_pack_vec4; OCCFLOW_CONV_PACK_VEC4=0 turns it off for A/B timing).
bool g_pack_vec4 = env_int("OCCFLOW_CONV_PACK_VEC4", 1) != 0;
// Rows of 4 outputs stored as one vec4 where aligned (conv2d_set_conv_vec4_store).
bool g_conv_vec4_store = env_int("OCCFLOW_CONV_VEC4_STORE", 1) != 0;
// Small planes packed in one flat range of invocations (conv2d_set_pack_flat).
bool g_pack_flat = env_int("OCCFLOW_CONV_PACK_FLAT", 1) != 0;

// Whether packed weights are shared by the convs of a recording (Recorder::derived);
// OCCFLOW_CONV_SHARE_WEIGHTS=0 packs them for every conv (A/B timing).
bool g_share_packed_weights = env_int("OCCFLOW_CONV_SHARE_WEIGHTS", 1) != 0;

// n workgroups as x * y >= n with x <= g_max_grid_x (the surplus ones return at once).
GridXY grid_xy(uint32_t n) {
  if (n <= g_max_grid_x) return {n, 1};
  const uint32_t x = g_max_grid_x;
  return {x, (n + x - 1) / x};
}

size_t align4(size_t v) {
  return (v + 3) / 4 * 4;
}

// conv2d_pack_input.comp: src (times LReLU'(yact) when yact is given) into dst.
// dst holds p_sncb channel blocks a sample (0: ncb); the ncb packed go to its first blocks.
void pack_input(Recorder& rec, const Tensor& src, const Tensor& yact, const Tensor& dst, int n,
                int c, int h, int w, uint32_t ncb, uint32_t hp, uint32_t wp, int pad, int up,
                uint32_t p_sncb = 0) {
  Context& ctx = rec.context();
  const bool lg = yact.defined();
  const Tensor& yy = lg ? yact : src;
  auto vs = view_pc(ctx, src), vy = view_pc(ctx, yy);
  require(uint64_t(hp) * wp < (1u << 24), "conv2d", "padded plane too large for the packing");
  // Rows of 4-pixel texels where every source offset is a whole texel (the shader's VEC4).
  auto texels4 = [](const ViewPC& v) { return v.off % 4 == 0 && v.cs % 4 == 0 && v.ns % 4 == 0; };
  const bool vec4 =
      g_pack_vec4 && up == 1 && w % 4 == 0 && wp >= uint32_t(pad + w) && texels4(vs) && texels4(vy);
  const uint32_t units = vec4 ? wp - 3 * uint32_t(w / 4) : wp;  // invocations a padded row
  // Planes of fewer than 4 workgroups' units in one flat range (the small levels).
  const uint64_t plane_units = uint64_t(hp) * units, total = plane_units * uint32_t(n) * ncb;
  const bool flat = g_pack_flat && plane_units < 256 && total < (1u << 22);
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
  const Kernel& k = ctx.kernels().get("conv2d_pack_input", 3,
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

// Packs w (transposed or not), packs src (times LReLU'(yact) when given), runs the conv.
// With `prepacked` (src already packed in g's layout) only the weights are packed.
void run_packed_slice(Recorder& rec, const char* op, const Packed& g, const Tensor& src,
                      const Tensor& yact, const Tensor& w, bool transpose, const Tensor& bias,
                      const Tensor& dst, bool lrelu, bool accumulate, const Tensor& scratch,
                      bool pack_weights, const Tensor& prepacked) {
  Context& ctx = rec.context();
  const bool pre = prepacked.defined();
  auto regions = carve(ctx, op, scratch, {g.weight_floats(), pre ? 0 : g.input_floats()});
  Tensor pw = regions[0];
  const Tensor& px = pre ? prepacked : regions[1];
  if (g_share_packed_weights) {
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
    const Kernel& k = ctx.kernels().get("conv2d_pack_weights", 2, {}, 0b01);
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
  // Workgroups of 8 slots, on a 2-D grid when one row of workgroups would pass the limit.
  const uint32_t slots = uint32_t(g.n) * g.nby * g.n_inv;
  const GridXY grid = grid_xy(groups(slots, 8));
  for (uint32_t cb0 = 0; cb0 < g.ncb; cb0 += g.cbc) {
    const uint32_t nc = std::min(g.cbc, g.ncb - cb0);
    const int c0 = int(cb0) * 8, cc = std::min(int(nc) * 8, g.cin - c0);
    const bool first = cb0 == 0, last = cb0 + nc == g.ncb;
    if (!pre)
      pack_input(rec, src.channels(c0, cc), yact.defined() ? yact.channels(c0, cc) : yact, px, g.n,
                 cc, g.src_h, g.src_w, nc, g.hp, g.wp, g.pad, g.up);
    for (uint32_t ob0 = 0; ob0 < g.nob; ob0 += obc) {
      const uint32_t nb = std::min(obc, g.nob - ob0);
      const int o0 = int(ob0) * C, oc = std::min(int(nb) * C, g.cout - o0);
      const Tensor d = dst.channels(o0, oc);
      auto vo = view_pc(ctx, d);
      // The shader's ACCUM, NCH (a lone output block's channels) and CU (a lone input block's).
      const int acc = accumulate || !first ? 1 : 0;
      // (32 and 8: all, the shader's defaults, so full blocks share one pipeline).
      const int nch = nb == 1 && oc < C ? oc : 32, cu = nc == 1 && cc < 8 ? cc : 8;
      // The shader's VEC4_STORE: a lane's 4 pixels of a row consecutive and 4-aligned in Y.
      const bool v4 = g_conv_vec4_store && g.P == 4 && (g.stride == 2 || g.dil == 1) &&
                      g.wo % 4 == 0 && vo.off % 4 == 0 && vo.cs % 4 == 0 && vo.ns % 4 == 0;
      const Kernel& k = ctx.kernels().get(
          "conv2d_conv", 4, {g.k, g.stride, g.dil, g.P, g.M, g.R, acc, nch, cu, v4 ? 1 : 0},
          0b0011);
      struct {
        uint32_t xp_off8, wp_off8, b_off, y_off, y_cs, y_ns;
        uint32_t ncb, w_ncb, cb0, ob0, hp, wp, cout, ho, wo, nby;
        uint32_t has_bias, lrelu, x_sncb, n_inv, slots;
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
           slots};
      rec.dispatch(k, {in_texels4(px), in_texels4(pw), in(bb), out(d)}, pc, grid.x, grid.y, nb);
    }
  }
}

// Runs a packed conv over the batch in slices of g.n samples (the packed input of a slice
// stays under g_max_packed_bytes, so every binding fits maxStorageBufferRange); the scratch
// regions are reused by each slice (the recorder orders the reuse).
void run_packed(Recorder& rec, const char* op, const Packed& g, const Tensor& src,
                const Tensor& yact, const Tensor& w, bool transpose, const Tensor& bias,
                const Tensor& dst, bool lrelu, bool accumulate, const Tensor& scratch,
                const Tensor& prepacked = {}) {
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
                     prepacked.defined() ? prepacked.batch(n0, cnt) : prepacked);
  }
}

// Samples a slice such that a slice's packed operands (per_sample floats each sample)
// stay under g_max_packed_bytes.
int slice_n(int n, size_t per_sample_floats) {
  const uint64_t fit = g_max_packed_bytes / (4 * std::max<size_t>(per_sample_floats, 1));
  return int(std::clamp<uint64_t>(fit, 1, uint64_t(n)));
}

// When one sample's packed input would pass `budget` bytes: one sample at a time, in
// chunks of as many channel blocks as fit (at least one). Returns whether it chunked.
bool chunk_channel_blocks(Packed& g, uint64_t budget) {
  const uint64_t fit_cb = budget / (4ull * g.hp * g.wp * 8);
  if (fit_cb >= g.ncb) return false;
  g.n = 1;
  g.cbc = uint32_t(std::max<uint64_t>(fit_cb, 1));
  return true;
}

// g1 plans one sample: slices of whole samples, or of one sample in channel chunks when a
// sample alone passes g_max_packed_bytes.
Packed sliced(const Packed& g1, int n) {
  Packed g = g1;
  if (!chunk_channel_blocks(g, g_max_packed_bytes)) g.n = slice_n(n, g1.input_floats());
  return g;
}

// Tiles of the conv kernel: R rows x P pixels x 8 M channels a lane. Measured on lavapipe
// (2 cores, CPU time per run): R = 4, P = 2, M = 2, R = 2, P = 4, M = 2 and R = 3, P = 3,
// M = 2 are best, ~10% ahead of R = 1, P = 3, M = 2 and far ahead of larger P (register
// spills) or M = 1 (more input loads a product); small cout takes M = 1. Rows of 4 pixels
// (R = 2, P = 4) where a row's pixels are adjacent and its width a multiple of 4: 3-8%
// faster there (most on the grad-input of a dense block's narrow convs, whose few
// channel blocks leave the stores a larger share); else R = 4, P = 2. The 2 x 4 tile is
// taken only where its packed rows are as wide as the 4 x 2 tile's (e.g. widths that are
// multiples of 32), so mirrors and grad-input's packed dy keep the columns grad-weight (2 pixels a
// lane) reads. OCCFLOW_CONV_{R,P,M} override (tuning).
struct Tile {
  int P, R;
};
Tile conv_tile(int k, int stride, int dil, int ho, int wo) {
  bool rows4 = (stride == 2 || dil == 1) && wo % 4 == 0 && k < 5;
  if (rows4) {
    const int src_h = (ho - 1) * stride + 1, src_w = (wo - 1) * stride + 1;
    rows4 = plan(k, stride, dil, 1, 1, 8, src_h, src_w, 8, ho, wo, 4, 1, 2).wp ==
            plan(k, stride, dil, 1, 1, 8, src_h, src_w, 8, ho, wo, 2, 1, 4).wp;
  }
  // k >= 5 keeps one row: its unrolled body (k*k taps) would take seconds to compile.
  const int r = k >= 5 ? 1 : rows4 ? 2 : 4;
  return {env_int("OCCFLOW_CONV_P", rows4 ? 4 : 2), env_int("OCCFLOW_CONV_R", r)};
}
int conv_m(int cout) {
  return env_int("OCCFLOW_CONV_M", cout <= 8 ? 1 : 2);
}

// Plans for one slice of the batch (g.n samples).
Packed forward_plan(const Shape& x, int cout, const Conv2dParams& p0) {
  const Conv2dParams p = effective(x, p0);
  const Tile t = conv_tile(p.k, p.stride, p.dilation, p.out_size(x.h), p.out_size(x.w));
  Packed g = sliced(plan(p.k, p.stride, p.dilation, 1, 1, x.c, x.h, x.w, cout, p.out_size(x.h),
                         p.out_size(x.w), t.P, conv_m(cout), t.R),
                    x.n);
  g.src_k = p0.k;
  return g;
}

// grad input = a stride-1 conv of dy (upsampled by the stride) with transposed weights.
Packed grad_input_plan(const Shape& x, int cout, const Conv2dParams& p0) {
  const Conv2dParams p = effective(x, p0);
  const Tile t = conv_tile(p.k, 1, p.dilation, x.h, x.w);
  Packed g = sliced(plan(p.k, 1, p.dilation, p.stride, 1, cout, p.out_size(x.h), p.out_size(x.w),
                         x.c, x.h, x.w, t.P, conv_m(x.c), t.R),
                    x.n);
  g.src_k = p0.k;
  return g;
}

// The geometry of a mirror (conv2d_mirror_shape) of inputs of shape x: the forward plan's,
// for the whole batch and every channel block (readers bind it whole as texels).
Packed mirror_plan(const Shape& x, int cout, const Conv2dParams& p) {
  const Tile t = conv_tile(p.k, p.stride, p.dilation, p.out_size(x.h), p.out_size(x.w));
  return plan(p.k, p.stride, p.dilation, 1, x.n, x.c, x.h, x.w, cout, p.out_size(x.h),
              p.out_size(x.w), t.P, conv_m(cout), t.R);
}

void check_mirror(const char* op, const Tensor& mirror, const Packed& g) {
  require(mirror.n() == g.n && mirror.c() >= int(g.ncb) && mirror.h() == int(g.hp) &&
              mirror.w() == int(g.wp) * 8,
          op,
          fmt::format("mirror {} does not hold {} samples of {} channel blocks of {}x{} pixels",
                      mirror.shape().str(), g.n, g.ncb, g.hp, g.wp));
}

}  // namespace

std::optional<Shape> conv2d_mirror_shape(Context& ctx, Shape x, const Conv2dParams& p) {
  check_params("conv2d_mirror_shape", p);
  // OCCFLOW_CONV_MIRROR=0 turns mirrors off (each conv packs its input, as for A/B timing
  // or to save the memory a mirror holds from the forward to the weight gradient).
  if (!blocked_supported(ctx) || env_int("OCCFLOW_CONV_NAIVE", 0) ||
      !env_int("OCCFLOW_CONV_MIRROR", 1) || reduces_to_1x1(x, p))
    return std::nullopt;
  const Packed g = mirror_plan(x, 8, p);
  if (uint64_t(g.hp) * g.wp >= (1u << 24)) return std::nullopt;  // the packing's row division
  const Shape s{x.n, int(g.ncb), int(g.hp), int(g.wp) * 8};
  if (uint64_t(s.numel()) / 4 > ctx.limits().maxTexelBufferElements) return std::nullopt;
  return s;
}

void conv2d_pack_mirror(Recorder& rec, const Tensor& x, int c0, int c1, const Tensor& mirror,
                        const Conv2dParams& p) {
  const char* op = "conv2d_pack_mirror";
  check_params(op, p);
  require(0 <= c0 && c0 < c1 && c1 <= x.c(), op,
          fmt::format("channels [{}, {}) of {}", c0, c1, x.shape().str()));
  Packed g = mirror_plan(x.shape(), 8, p);
  check_mirror(op, mirror, g);
  Context& ctx = rec.context();
  const int b0 = c0 / 8, nb = (c1 + 7) / 8 - b0;
  const Tensor dst = mirror.channels(b0, nb);
  // Each dispatch's destination must bind within maxStorageBufferRange: blocks in chunks
  // when one sample's pass it, samples in slices.
  const int bfit = std::min(nb, channels_fitting(ctx, dst.batch(0, 1)));
  for (int cb = 0; cb < nb; cb += bfit) {
    const int bn = std::min(bfit, nb - cb), ch0 = 8 * (b0 + cb), chn = std::min(8 * bn, c1 - ch0);
    const Tensor d = dst.channels(cb, bn);
    over_batch_slices(ctx, {d}, x.n(), [&](int n0, int cnt) {
      pack_input(rec, x.batch(n0, cnt).channels(ch0, chn), Tensor{}, d.batch(n0, cnt), cnt, chn,
                 x.h(), x.w(), uint32_t(bn), g.hp, g.wp, g.pad, 1, sample_blocks(mirror));
    });
  }
}

bool conv2d_set_conv_vec4_store(bool on) {
  return std::exchange(g_conv_vec4_store, on);
}

bool conv2d_set_pack_flat(bool on) {
  return std::exchange(g_pack_flat, on);
}

bool conv2d_set_pack_vec4(bool on) {
  return std::exchange(g_pack_vec4, on);
}

int conv2d_set_grad_weight_pieces(int q) {
  const int old = g_gw_pieces;
  g_gw_pieces = std::clamp(q, 1, 4);
  return old;
}

uint32_t conv2d_set_max_grid_x(uint32_t groups) {
  const uint32_t old = g_max_grid_x;
  g_max_grid_x = std::clamp<uint32_t>(groups, 1, 65535);
  return old;
}

uint64_t conv2d_set_max_packed_bytes(uint64_t bytes) {
  uint64_t old = g_max_packed_bytes;
  g_max_packed_bytes = std::max<uint64_t>(bytes, 4);
  return old;
}

size_t conv2d_forward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p, bool mirror) {
  if (mirror) return mirror_plan(x_shape, cout, p).weight_floats() + kSlack + 16;
  return forward_plan(x_shape, cout, p).floats() + kSlack + 16;
}

void conv2d_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                    const Tensor& y, const Conv2dParams& p, const Tensor& scratch,
                    const Tensor& mirror) {
  const char* op = "conv2d_forward";
  check_params(op, p);
  const int cout = w.n();
  check_weights(op, w, b, x.c(), cout, p);
  require(b.defined(), op, "bias required");
  Shape ys = out_shape(x.shape(), cout, p);
  require(y.shape() == ys, op,
          fmt::format("output {} != expected {} for input {}", y.shape().str(), ys.str(),
                      x.shape().str()));
  Context& ctx = rec.context();
  rec.add_flops(pass_flops(x.shape(), cout, p));
  if (mirror.defined()) {
    require(conv2d_mirror_shape(ctx, x.shape(), p).has_value(), op,
            "this conv cannot read a mirror (see conv2d_mirror_shape)");
    const Packed g = mirror_plan(x.shape(), cout, p);
    check_mirror(op, mirror, g);
    run_packed(rec, op, g, x, Tensor{}, w, false, b, y, p.lrelu, false, scratch, mirror);
    return;
  }
  if (blocked_supported(ctx) && !env_int("OCCFLOW_CONV_NAIVE", 0)) {
    run_packed(rec, op, forward_plan(x.shape(), cout, p), x, Tensor{}, w, false, b, y, p.lrelu,
               false, scratch);
    return;
  }
  auto vx = view_pc(ctx, x), vy = view_pc(ctx, y);
  struct {
    uint32_t x_off, x_cs, x_ns, y_off, y_cs, y_ns, w_off, b_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu;
  } pc{vx.off,
       vx.cs,
       vx.ns,
       vy.off,
       vy.cs,
       vy.ns,
       bind_offset(ctx, w),
       bind_offset(ctx, b),
       uint32_t(x.n()),
       uint32_t(x.c()),
       uint32_t(x.h()),
       uint32_t(x.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u};
  const Kernel& k = ctx.kernels().get("conv2d_naive_forward", 4);
  rec.dispatch(k, {in(x), in(w), in(b), out(y)}, pc, groups(uint64_t(ys.numel()), 64));
}

size_t conv2d_grad_input_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p) {
  return grad_input_plan(x_shape, cout, p).floats() + kSlack + 16;
}

namespace {

void check_grad_input(const char* op, const Tensor& dy, const Tensor& y, const Tensor& w,
                      const Tensor& dx, const Conv2dParams& p) {
  check_params(op, p);
  const int cout = w.n();
  check_weights(op, w, Tensor{}, dx.c(), cout, p);
  Shape ys = out_shape(dx.shape(), cout, p);
  require(dy.shape() == ys, op,
          fmt::format("output gradient {} != expected {} for input {}", dy.shape().str(), ys.str(),
                      dx.shape().str()));
  require(!p.lrelu || y.shape() == ys, op, "forward output y required for the fused LReLU");
}

}  // namespace

void conv2d_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                       const Tensor& dx, const Conv2dParams& p, bool accumulate,
                       const Tensor& scratch) {
  const char* op = "conv2d_grad_input";
  check_grad_input(op, dy, y, w, dx, p);
  const int cout = w.n();
  const Shape ys = out_shape(dx.shape(), cout, p);
  const Tensor& yy = p.lrelu ? y : dy;
  Context& ctx = rec.context();
  rec.add_flops(pass_flops(dx.shape(), cout, p));
  if (blocked_supported(ctx) && !env_int("OCCFLOW_CONV_NAIVE", 0)) {
    run_packed(rec, op, grad_input_plan(dx.shape(), cout, p), dy, p.lrelu ? y : Tensor{}, w, true,
               Tensor{}, dx, false, accumulate, scratch);
    return;
  }
  auto vg = view_pc(ctx, dy), vy = view_pc(ctx, yy), vx = view_pc(ctx, dx);
  struct {
    uint32_t dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, dx_off, dx_cs, dx_ns, w_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu, accumulate;
  } pc{vg.off,
       vg.cs,
       vg.ns,
       vy.off,
       vy.cs,
       vy.ns,
       vx.off,
       vx.cs,
       vx.ns,
       bind_offset(ctx, w),
       uint32_t(dx.n()),
       uint32_t(dx.c()),
       uint32_t(dx.h()),
       uint32_t(dx.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u,
       accumulate ? 1u : 0u};
  const Kernel& k = ctx.kernels().get("conv2d_naive_grad_input", 4);
  rec.dispatch(k, {in(dy), in(yy), in(w), out(dx)}, pc, groups(uint64_t(dx.numel()), 64));
}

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
bool grad_weight_reads_mirror(const Shape& xs, int cout, const Conv2dParams& p);

// Whether grad-weight's workgroups take every kernel row (the shader's ALL_ROWS: 3x3 stride
// 1 after the 1x1 reduction; conv2d_set_grad_weight_all_rows, OCCFLOW_CONV_GW_ALL_ROWS).
bool g_gw_all_rows = env_int("OCCFLOW_CONV_GW_ALL_ROWS", 1) != 0;
// Whether its lanes take stacks of rows (the shader's STACKED; OCCFLOW_CONV_GW_STACKED=0:
// independent slots).
bool g_gw_stacked = env_int("OCCFLOW_CONV_GW_STACKED", 1) != 0;
bool gw_all_rows(const Conv2dParams& ep) {
  return g_gw_all_rows && ep.k == 3 && ep.stride == 1;
}
// The rows a stack holds where a lane's slots are stacked rows (the shader's STACKED:
// all kernel rows, dilation 1, output height ho a multiple of the slots), else 0. Chunks
// then hold whole stacks.
uint32_t gw_stack_rows(const Conv2dParams& ep, int ho) {
  const int q = g_gw_pieces;
  return g_gw_stacked && q > 1 && gw_all_rows(ep) && ep.dilation == 1 && ho % q == 0 ? uint32_t(q)
                                                                                     : 0u;
}

// mirror: x is read from a mirror (not packed, so not counted in the budget).
GradWeightPlan grad_weight_plan(const Shape& xs, int cout, const Conv2dParams& p0,
                                bool mirror = false) {
  const Conv2dParams p = effective(xs, p0);
  GradWeightPlan g{};
  const int P = env_int("OCCFLOW_CONV_GW_P", 2), ho = p.out_size(xs.h), wo = p.out_size(xs.w);
  g.x = plan(p.k, p.stride, p.dilation, 1, 1, xs.c, xs.h, xs.w, cout, ho, wo, P, 1);
  g.segs = g.x.gx;
  // Flat slots where the row-by-row loop would leave a quarter or more of the lanes idle;
  // with q > 1 slots a lane an iteration always (each loaded sum takes q times the products).
  g.flat = (g_gw_pieces > 1 || 4 * g.x.n_inv <= 3 * 8 * g.segs) && uint64_t(xs.n) * ho < (1u << 24);
  // The row loop's lanes read column blocks up to segs * 8 - 1: x and g that wide.
  if (!g.flat)
    g.x = plan(p.k, p.stride, p.dilation, 1, 1, xs.c, xs.h, xs.w, cout, ho, wo, P, 1, 1, true);
  const int last = g.flat ? int(g.x.n_inv) - 1 : int(g.segs) * 8 - 1, d = p.dilation;
  const int max_ox = p.stride == 1 ? (last / d) * P * d + last % d + (P - 1) * d : last * P + P - 1;
  g.wpg = uint32_t(max_ox + 1);
  g.ncb_g = uint32_t((cout + 7) / 8);
  // x in channel chunks when one sample's packed x would take more than half the packing
  // budget (the other half is for g).
  if (mirror)  // x read from the mirror, every channel block at once (cbc stays ncb)
    g.x.n = slice_n(xs.n, g.g_floats());
  else if (!chunk_channel_blocks(g.x, g_max_packed_bytes / 2))
    g.x.n = slice_n(xs.n, g.x.input_floats() + g.g_floats());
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
      g.flat ? (kMinIterations * 8 * uint32_t(g_gw_pieces) + g.x.n_inv - 1) / g.x.n_inv
             : (kMinIterations + g.segs - 1) / g.segs;
  g.rows_per_chunk = std::max(g.rows_per_chunk, std::min(min_rows, slice_rows));
  if (const uint32_t q = gw_stack_rows(p, g.x.ho))  // whole stacks a chunk
    g.rows_per_chunk = (g.rows_per_chunk + q - 1) / q * q;
  while (4ull * all_chunks() * g.entries > kPartialBytes &&
         g.rows_per_chunk < uint32_t(xs.n * g.x.ho))
    g.rows_per_chunk *= 2;
  g.chunks_per_slice = chunks_of(g.x.n);
  g.chunks = all_chunks();
  return g;
}

bool grad_weight_reads_mirror(const Shape& xs, int cout, const Conv2dParams& p) {
  const Packed m = mirror_plan(xs, cout, p), gx = grad_weight_plan(xs, cout, p, true).x;
  return m.wp == gx.wp && m.hp >= gx.hp;
}

// conv2d_reduce_partials.comp: dw, db (+)= the fixed-order sum of the chunks' partials.
// taps > 1: the partials hold only the centre tap of each of dw's k x k kernels (taps = k*k).
void reduce_partials(Recorder& rec, const Tensor& part, const Tensor& dw, const Tensor& db,
                     uint32_t nw, uint32_t ne, uint32_t nc, bool accumulate, uint32_t taps = 1) {
  Context& ctx = rec.context();
  struct {
    uint32_t p_off, dw_off, db_off, n_w, n_entries, n_chunks, accumulate, taps, centre;
  } pc{bind_offset(ctx, part),
       bind_offset(ctx, dw),
       bind_offset(ctx, db),
       nw,
       ne,
       nc,
       accumulate ? 1u : 0u,
       taps,
       (taps - 1) / 2};
  const Kernel& k = ctx.kernels().get("conv2d_reduce_partials", 3);
  rec.dispatch(k, {in(part), out(dw), out(db)}, pc, groups(uint64_t(nw) * taps + (ne - nw), 64));
}

}  // namespace

size_t conv2d_grad_weight_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p,
                                         bool mirror) {
  Shape ys = out_shape(x_shape, cout, p);
  size_t entries = size_t(cout) * x_shape.c * p.k * p.k + cout;
  mirror = mirror && grad_weight_reads_mirror(x_shape, cout, p);
  GradWeightPlan g = grad_weight_plan(x_shape, cout, p, mirror);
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
                         bool use_mirror, const SharedDy* shared) {
  Context& ctx = rec.context();
  const int cout = dw.n();
  const Shape ys = out_shape(x.shape(), cout, p);
  GradWeightPlan g = grad_weight_plan(x.shape(), cout, p, use_mirror);
  const Conv2dParams ep = effective(x.shape(), p);
  if (use_mirror) check_mirror(op, mirror, mirror_plan(x.shape(), cout, p));
  auto r =
      carve(ctx, op, scratch,
            {use_mirror ? 0 : g.x.input_floats(), shared ? 0 : g.g_floats(), g.partial_floats()});
  const Tensor &pg = shared ? shared->packed : r[1], &part = r[2];
  // g's planes: unpadded (ho x wpg), or grad-input's zero-padded ones (read from (pad, pad)).
  const uint32_t g_hp = shared ? shared->hp : uint32_t(ys.h), g_wp = shared ? shared->wp : g.wpg;
  const uint32_t g_pad = shared ? shared->pad : 0;
  const int q = g_gw_pieces;
  const bool flat = g.flat;
  // One chunk in all (and no 1x1 reduction): the kernel writes dw and db itself.
  const bool direct = g.chunks == 1 && ep.k == p.k;
  const bool all_rows = gw_all_rows(ep);
  // The shader's STACKED: a lane's q slots are rows oy .. oy + q - 1 of the same columns
  // (they share x rows); each stack lies in one image and one chunk (the plan made chunks
  // of whole stacks).
  const uint32_t stack = gw_stack_rows(ep, ys.h);
  const bool stacked = flat && stack != 0 && g.rows_per_chunk % stack == 0;
  // The shader's NO / NI: the channels of a lone output / input block (8: all).
  const int no = std::min(cout, 8), ni = std::min(x.c(), 8);
  const Kernel& k1 =
      ctx.kernels().get("conv2d_grad_weight", 4,
                        {ep.k, ep.stride, ep.dilation, g.x.P, flat ? 1 : 0, direct ? 1 : 0,
                         flat ? q : 1, no, ni, all_rows ? 1 : 0, stacked ? 1 : 0},
                        0b0011);
  uint32_t chunk0 = 0;
  for (int n0 = 0; n0 < x.n(); n0 += g.x.n) {
    const int cnt = std::min(g.x.n, x.n() - n0);
    if (!shared)
      pack_input(rec, dy.batch(n0, cnt), p.lrelu ? y.batch(n0, cnt) : Tensor{}, pg, cnt, cout, ys.h,
                 ys.w, g.ncb_g, uint32_t(ys.h), g.wpg, 0, 1);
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
                   g.x.hp, g.x.wp, ep.pad(), 1);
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
      rec.dispatch(k1, {in_texels4(px), in_texels4(pg), out(direct ? dw : part), out(db)}, pc,
                   chunks, g.ncb_g * nc, all_rows ? 1u : uint32_t(ep.k));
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
                  const Conv2dParams& p) {
  return mirror.defined() && grad_weight_reads_mirror(xs, cout, p) &&
         conv2d_mirror_shape(ctx, xs, p).has_value();
}

// Whether conv2d_backward's geometry lets grad-weight read grad-input's packing of dy:
// stride 1 (after a 1x1 reduction), the whole batch packed in one piece, rows as wide as
// grad-weight's g rows plus the padding (then grad-input's planes are grad-weight's,
// zero-padded by `pad` on every side; grad-input's tile may be 2 x 4 where grad-weight
// takes 2 pixels a lane).
bool shares_dy_geometry(const Shape& xs, int cout, const Conv2dParams& p) {
  if (effective(xs, p).stride != 1) return false;
  const Packed gi = grad_input_plan(xs, cout, p);
  const GradWeightPlan gw = grad_weight_plan(xs, cout, p);
  return gi.n == xs.n && gi.cbc == gi.ncb && gi.wp == gw.wpg + 2 * uint32_t(gi.pad) &&
         gi.hp >= uint32_t(gi.ho + 2 * gi.pad);
}

// Scratch floats of grad-input's part of conv2d_backward's scratch (rounded to 256 bytes).
size_t backward_input_part(const Shape& xs, int cout, const Conv2dParams& p) {
  return (conv2d_grad_input_scratch_floats(xs, cout, p) + 63) / 64 * 64;
}

}  // namespace

void conv2d_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                        const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                        const Tensor& scratch, const Tensor& mirror) {
  const char* op = "conv2d_grad_weight";
  check_grad_weight(op, dy, y, x, dw, db, p);
  const int cout = dw.n();
  const Shape ys = out_shape(x.shape(), cout, p);
  const bool use_mirror = reads_mirror(rec.context(), mirror, x.shape(), cout, p);
  size_t need = conv2d_grad_weight_scratch_floats(x.shape(), cout, p, use_mirror);
  require(scratch.defined() && size_t(scratch.numel()) >= need && scratch.contiguous(), op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  const Tensor& yy = p.lrelu ? y : dy;
  Context& ctx = rec.context();
  rec.add_flops(pass_flops(x.shape(), cout, p));
  if (blocked_supported(ctx) && !env_int("OCCFLOW_CONV_NAIVE", 0)) {
    grad_weight_blocked(rec, op, dy, y, x, dw, db, p, accumulate, scratch, mirror, use_mirror,
                        nullptr);
    return;
  }
  const uint32_t nw = uint32_t(dw.numel()), ne = nw + uint32_t(cout), nc = n_chunks(ys);
  Tensor part = scratch.reshaped(Shape{1, 1, 1, int(scratch.numel())});
  auto vg = view_pc(ctx, dy), vy = view_pc(ctx, yy), vx = view_pc(ctx, x);
  struct {
    uint32_t dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, x_off, x_cs, x_ns, p_off;
    uint32_t n, cin, h, w, cout, ho, wo;
    uint32_t k, stride, dil, pad, lrelu, chunk_px;
  } pc{vg.off,
       vg.cs,
       vg.ns,
       vy.off,
       vy.cs,
       vy.ns,
       vx.off,
       vx.cs,
       vx.ns,
       bind_offset(ctx, part),
       uint32_t(x.n()),
       uint32_t(x.c()),
       uint32_t(x.h()),
       uint32_t(x.w()),
       uint32_t(cout),
       uint32_t(ys.h),
       uint32_t(ys.w),
       uint32_t(p.k),
       uint32_t(p.stride),
       uint32_t(p.dilation),
       uint32_t(p.pad()),
       p.lrelu ? 1u : 0u,
       kChunkPx};
  const Kernel& k1 = ctx.kernels().get("conv2d_naive_grad_weight", 4);
  rec.dispatch(k1, {in(dy), in(yy), in(x), out(part)}, pc, groups(ne, 64), nc);
  reduce_partials(rec, part, dw, db, nw, ne, nc, accumulate);
}

size_t conv2d_backward_scratch_floats(Shape x_shape, int cout, const Conv2dParams& p, bool mirror) {
  const size_t gw = conv2d_grad_weight_scratch_floats(x_shape, cout, p, mirror);
  if (!shares_dy_geometry(x_shape, cout, p))
    return std::max(conv2d_grad_input_scratch_floats(x_shape, cout, p), gw);
  return backward_input_part(x_shape, cout, p) + gw;
}

void conv2d_backward(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                     const Tensor& w, const Tensor& dx, const Tensor& dw, const Tensor& db,
                     const Conv2dParams& p, bool accumulate_dx, bool accumulate_w,
                     const Tensor& scratch, const Tensor& mirror) {
  const char* op = "conv2d_backward";
  Context& ctx = rec.context();
  const int cout = w.n();
  const bool shared = dx.defined() && dw.defined() && blocked_supported(ctx) &&
                      !env_int("OCCFLOW_CONV_NAIVE", 0) && shares_dy_geometry(x.shape(), cout, p) &&
                      samples_fitting(ctx, dx) >= x.n();
  if (!shared) {
    if (dx.defined()) conv2d_grad_input(rec, dy, y, w, dx, p, accumulate_dx, scratch);
    if (dw.defined()) conv2d_grad_weight(rec, dy, y, x, dw, db, p, accumulate_w, scratch, mirror);
    return;
  }
  check_grad_input(op, dy, y, w, dx, p);
  check_grad_weight(op, dy, y, x, dw, db, p);
  const bool use_mirror = reads_mirror(ctx, mirror, x.shape(), cout, p);
  const size_t need = conv2d_backward_scratch_floats(x.shape(), cout, p, use_mirror);
  require(scratch.defined() && scratch.contiguous() && size_t(scratch.numel()) >= need, op,
          fmt::format("scratch must be contiguous with >= {} floats", need));
  rec.add_flops(2.0 * pass_flops(x.shape(), cout, p));  // grad-input and grad-weight
  // Grad-input's part of the scratch first (its packed dy stays there for grad-weight).
  const size_t a = backward_input_part(x.shape(), cout, p);
  const Tensor sa(scratch.buffer(), scratch.offset(), Shape{1, 1, 1, int(a)});
  const Tensor sb(scratch.buffer(), scratch.offset() + 4 * a,
                  Shape{1, 1, 1, int(size_t(scratch.numel()) - a)});
  const Packed gi = grad_input_plan(x.shape(), cout, p);
  run_packed(rec, op, gi, dy, p.lrelu ? y : Tensor{}, w, true, Tensor{}, dx, false, accumulate_dx,
             sa);
  const auto regions = carve(ctx, op, sa, {gi.weight_floats(), gi.input_floats()});
  const SharedDy sd{regions[1], gi.hp, gi.wp, uint32_t(gi.pad)};
  grad_weight_blocked(rec, op, dy, y, x, dw, db, p, accumulate_w, sb, mirror, use_mirror, &sd);
}

bool conv2d_set_grad_weight_all_rows(bool on) {
  return std::exchange(g_gw_all_rows, on);
}

}  // namespace occ::ops

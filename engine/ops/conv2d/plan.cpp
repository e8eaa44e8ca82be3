// conv2d's checks and the packed kernels' plans: tile, packing geometry, slicing.
#include <fmt/format.h>

#include <algorithm>
#include <utility>
#include <vector>

#include "engine/ops/conv2d/internal.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops::conv2d_detail {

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

// Columns: the conv kernel's slots enumerate (image, row block, column block) in one flat
// range, so no invocation reads past column block n_inv - 1 of a row and the padded width
// covers just those (`lane_rows`: as many as the `lanes` lanes of row-by-row workgroups,
// gx * lanes blocks, for grad-weight's row loop).
Packed plan(int k, int stride, int dil, int up, int n, int cin, int src_h, int src_w, int cout,
            int ho, int wo, int P, int M, int R, bool lane_rows, int lanes) {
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
  g.gx = uint32_t((n_inv + lanes - 1) / lanes);
  const int last = lane_rows ? int(g.gx) * lanes - 1 : n_inv - 1;
  int max_col;
  if (stride == 1)
    max_col = (last / dil) * P * dil + last % dil + (P - 1 + k - 1) * dil;
  else
    max_col = stride * (last * P + P - 1) + (k - 1) * dil;
  g.wp = uint32_t(max_col + 1);
  // Rows are blocked like columns (R rows an invocation, spaced by dil for stride 1; rows
  // past the end are computed and not stored: conv_tile fits R to the map).
  g.R = R;
  g.nby = uint32_t(stride == 1 ? (ho + R * dil - 1) / (R * dil) * dil : (ho + R - 1) / R);
  const int lastb = int(g.nby) - 1;
  const int max_oy =
      stride == 1 ? (lastb / dil) * R * dil + lastb % dil + (R - 1) * dil : lastb * R + R - 1;
  g.hp = uint32_t(max_oy * stride + (k - 1) * dil + 1);
  return g;
}

GridXY grid_xy(uint32_t n, const Conv2dTuning& t) {
  if (n <= t.max_grid_x) return {n, 1};
  const uint32_t x = t.max_grid_x;
  return {x, (n + x - 1) / x};
}

// Samples a slice such that a slice's packed operands (per_sample floats each sample)
// stay under `budget` bytes.
int slice_n(int n, size_t per_sample_floats, uint64_t budget) {
  const uint64_t fit = budget / (4 * std::max<size_t>(per_sample_floats, 1));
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
// sample alone passes t.max_packed_bytes.
Packed sliced(const Packed& g1, int n, const Conv2dTuning& t) {
  Packed g = g1;
  if (!chunk_channel_blocks(g, t.max_packed_bytes))
    g.n = slice_n(n, g1.input_floats(), t.max_packed_bytes);
  return g;
}

// Tiles of the conv kernel: R rows x P pixels x 8 M channels a lane. R = 4, P = 2 (M = 2,
// M = 1 for small cout); rows of 4 pixels (P = 4; R = 4 at 16 lanes on maps of 8 rows or
// more, else 2) where a row's pixels are adjacent, its width a multiple of 4 and its
// packed rows as wide as the 4 x 2 tile's (so mirrors and grad-input's packed dy keep the
// columns grad-weight, 2 pixels a lane, reads), unless Conv2dTuning::rows4 is off.
// Conv2dTuning::tile_{p,r,m} override. Measurements: docs/BENCH.md, "conv2d tiles".
struct Tile {
  int P, R;
};
Tile conv_tile(int k, int stride, int dil, int ho, int wo, const Conv2dTuning& t) {
  bool rows4 = t.rows4 && (stride == 2 || dil == 1) && wo % 4 == 0 && k < 5;
  if (rows4) {
    const int src_h = (ho - 1) * stride + 1, src_w = (wo - 1) * stride + 1;
    rows4 = plan(k, stride, dil, 1, 1, 8, src_h, src_w, 8, ho, wo, 4, 1, 2).wp ==
            plan(k, stride, dil, 1, 1, 8, src_h, src_w, 8, ho, wo, 2, 1, 4).wp;
  }
  // k >= 5 keeps one row: its unrolled body (k*k taps) would take seconds to compile.
  // Rows of 4 pixels take 4 rows a lane at 16 lanes where a map has 8 rows or more (each
  // fetched x pixel serves more products; with the kernel's pixel order), else 2 (4 rows
  // would leave lanes without work on a small map; at 8 lanes no faster, and twice the build).
  int r = t.tile_r ? t.tile_r : k >= 5 ? 1 : rows4 ? (t.lanes == 16 && ho >= 8 ? 4 : 2) : 4;
  // No more rows than a column of outputs has at that spacing (a dilation near the map's
  // height, or a 2-row map, would otherwise compute rows past the end), unless the tuning
  // keeps the tile's rows (one pipeline fewer).
  if (t.fit_rows) r = std::min(r, std::max(1, stride == 1 ? (ho + dil - 1) / dil : ho));
  return {t.tile_p ? t.tile_p : rows4 ? 4 : 2, r};
}
int conv_m(int cout, const Conv2dTuning& t) {
  return t.tile_m ? t.tile_m : cout <= 8 ? 1 : 2;
}

// Plans for one slice of the batch (g.n samples).
Packed forward_plan(const Shape& x, int cout, const Conv2dParams& p0, const Conv2dTuning& t) {
  const Conv2dParams p = effective(x, p0);
  const Tile tile = conv_tile(p.k, p.stride, p.dilation, p.out_size(x.h), p.out_size(x.w), t);
  Packed g = sliced(plan(p.k, p.stride, p.dilation, 1, 1, x.c, x.h, x.w, cout, p.out_size(x.h),
                         p.out_size(x.w), tile.P, conv_m(cout, t), tile.R),
                    x.n, t);
  g.src_k = p0.k;
  return g;
}

// grad input = a stride-1 conv of dy (upsampled by the stride) with transposed weights.
Packed grad_input_plan(const Shape& x, int cout, const Conv2dParams& p0, const Conv2dTuning& t) {
  const Conv2dParams p = effective(x, p0);
  const Tile tile = conv_tile(p.k, 1, p.dilation, x.h, x.w, t);
  Packed g = sliced(plan(p.k, 1, p.dilation, p.stride, 1, cout, p.out_size(x.h), p.out_size(x.w),
                         x.c, x.h, x.w, tile.P, conv_m(x.c, t), tile.R),
                    x.n, t);
  g.src_k = p0.k;
  return g;
}

// The geometry of a mirror (conv2d_mirror_shape) of inputs of shape x: the forward plan's,
// for the whole batch and every channel block (readers bind it whole as texels).
Packed mirror_plan(const Shape& x, int cout, const Conv2dParams& p, const Conv2dTuning& t) {
  const Tile tile = conv_tile(p.k, p.stride, p.dilation, p.out_size(x.h), p.out_size(x.w), t);
  return plan(p.k, p.stride, p.dilation, 1, x.n, x.c, x.h, x.w, cout, p.out_size(x.h),
              p.out_size(x.w), tile.P, conv_m(cout, t), tile.R);
}

void check_mirror(const char* op, const Tensor& mirror, const Packed& g) {
  require(mirror.n() == g.n && mirror.c() >= int(g.ncb) && mirror.h() == int(g.hp) &&
              mirror.w() == int(g.wp) * 8,
          op,
          fmt::format("mirror {} does not hold {} samples of {} channel blocks of {}x{} pixels",
                      mirror.shape().str(), g.n, g.ncb, g.hp, g.wp));
}

}  // namespace occ::ops::conv2d_detail

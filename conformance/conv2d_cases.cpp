// Conformance: conv2d forward, grad_input and grad_weight/grad_bias against the double
// reference (reference/conv2d_ref.h), whose backward is itself checked by central finite
// differences of sum(y * g). Sweeps k = 1/3/5, stride 1/2 with odd sizes, dilations up to
// 16 (most taps in the padding), channel counts not multiples of 4, batch 2-3, channel-slice
// views for x, y, dy and dx, accumulate on/off, fused LReLU on/off, and a weight gradient
// whose N*H*W reduction is past lavapipe's 65,535-iteration loop limit. The fused backward
// (conv2d_backward) is checked on every case beside the separate passes.
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <optional>

#include "conformance/harness.h"
#include "engine/ops/conv2d.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/recorder.h"
#include "reference/conv2d_ref.h"

namespace occ::conf {
namespace {

struct Case {
  Shape x;
  int cout;
  ops::Conv2dParams p;
  int pad_x = 0, pad_y = 0;  // channel padding around x/dx and y/dy (views when > 0)
  bool acc = false;          // backward accumulates into existing dx / dw / db
  bool fd = false;           // also check the reference backward by finite differences
  uint64_t max_packed = 0;   // > 0: force batch slicing or channel chunks of the packing
                             // (Conv2dTuning::max_packed_bytes)
  uint64_t max_binding = 0;  // > 0: plan bindings as if this were the device's limit
                             // (output-channel chunks and batch slices of dy / dx)
  int mirror = 0;  // > 0: x is the first x.c channels of a tensor with this many more, read
                   // through a mirror packed in three pieces (the last after the forward,
                   // as a dense block's next conv output lands in x's last block)
  uint32_t max_grid_x = 0;    // > 0: the conv kernel's grid rows hold this many workgroups
                              // (Conv2dTuning::max_grid_x: the 2-D grid of a huge conv)
  int gw_pieces = 0;          // > 0: grad-weight lanes take this many slots an iteration
                              // (Conv2dTuning::gw_pieces; 1: the row-by-row loop)
  bool pixel_pack = false;    // the input packing fetches 1 pixel at a time even where the
                              // width allows 4 (Conv2dTuning::pack_vec4 = false)
  bool gw_row = false;        // grad-weight's workgroups take one kernel row each even for a
                              // 3x3 stride-1 conv (Conv2dTuning::gw_all_rows = false)
  bool grid_pack = false;     // the input packing's 2-D grid (workgroups a plane) even for
                              // small planes (Conv2dTuning::pack_flat = false)
  bool scalar_store = false;  // the conv kernel stores pixel by pixel even where a row's 4
                              // are aligned (Conv2dTuning::conv_vec4_store = false)
  bool dil_spec = false;      // a dilated conv's rate is a specialisation constant of its own
                              // pipeline (Conv2dTuning::dil_shared = false)
  bool rows2 = false;         // the conv kernel's 4 x 2 tile even where a row's 4 pixels are
                              // aligned (Conv2dTuning::rows4 = false: inference's tuning)
  bool whole = false;         // the conv kernel takes whole channel blocks and the tile's rows
                              // on any map (Conv2dTuning::partial_blocks, fit_rows = false:
                              // inference's tuning)
  bool rate1_shared = false;  // rate-1 3x3 stride-1 convs on the dilated convs' pipeline
                              // (Conv2dTuning::dil_shared_rate1: one-pair inference's tuning)
  int gw_blocks = 0;          // > 0: grad-weight's workgroups take this many output blocks
                              // (Conv2dTuning::gw_blocks; the default depends on the lanes)
};

ref::ConvSpec spec(const ops::Conv2dParams& p) {
  return {p.k, p.stride, p.dilation, p.lrelu};
}

std::string describe(const Case& c) {
  return fmt::format(
      "x={} cout={} k={} s={} d={}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}", c.x.str(), c.cout, c.p.k,
      c.p.stride, c.p.dilation, c.p.lrelu ? " lrelu" : "",
      c.pad_x || c.pad_y ? fmt::format(" view{}/{}", c.pad_x, c.pad_y) : "", c.acc ? " acc" : "",
      c.max_packed ? fmt::format(" packed<={}", c.max_packed) : "",
      c.max_binding ? fmt::format(" binding<={}", c.max_binding) : "",
      c.mirror ? fmt::format(" mirror+{}", c.mirror) : "",
      c.max_grid_x ? fmt::format(" grid-x<={}", c.max_grid_x) : "",
      c.gw_pieces ? fmt::format(" gw-pieces={}", c.gw_pieces) : "",
      c.pixel_pack ? " pixel-pack" : "", c.gw_row ? " gw-row" : "", c.grid_pack ? " grid-pack" : "",
      c.scalar_store ? " scalar-store" : "", c.dil_spec ? " dil-spec" : "", c.rows2 ? " rows2" : "",
      c.whole ? " whole" : "", c.rate1_shared ? " rate1-shared" : "",
      c.gw_blocks ? fmt::format(" gw-blocks={}", c.gw_blocks) : "");
}

std::vector<Case> cases(bool quick) {
  using P = ops::Conv2dParams;
  std::vector<Case> v;
  // Small: checked against finite differences too.
  v.push_back({{2, 3, 7, 5}, 5, P{3, 1, 1, true}, 2, 1, false, true});
  v.push_back({{2, 5, 7, 5}, 3, P{3, 2, 1, false}, 1, 2, true, true});
  v.push_back({{3, 3, 1, 1}, 5, P{3, 1, 1, true}, 0, 1, true, true});
  v.push_back({{2, 5, 7, 5}, 3, P{1, 1, 1, true}, 0, 0, false, true});
  v.push_back({{2, 3, 9, 11}, 7, P{5, 2, 1, true}, 1, 0, false, true});
  v.push_back({{2, 4, 7, 5}, 5, P{3, 1, 16, true}, 1, 1, true, true});
  // Widths divisible by 4 (row-aligned views).
  v.push_back({{2, 3, 5, 4}, 4, P{3, 1, 1, true}, 1, 0, false, true});
  v.push_back({{2, 13, 8, 16}, 11, P{3, 1, 2, true}, 2, 1, true, false});
  // Dilation >= both sides: run as a 1x1 conv of the centre taps (d == side is the edge).
  v.push_back({{2, 6, 5, 5}, 7, P{3, 1, 5, true}, 0, 0, false, true});
  v.push_back({{2, 6, 5, 6}, 7, P{3, 1, 5, false}, 1, 0, false, true});
  v.push_back({{2, 5, 4, 3}, 6, P{5, 1, 4, true}, 0, 1, true, true});
  if (!quick) {
    v.push_back({{2, 5, 6, 9}, 6, P{3, 1, 2, false}, 0, 0, false, true});
    v.push_back({{1, 3, 1, 1}, 4, P{3, 2, 1, false}, 0, 0, false, true});
    v.push_back({{2, 3, 8, 7}, 3, P{1, 2, 1, true}, 2, 0, true, true});
  }
  // Larger: shader vs reference only.
  v.push_back({{2, 5, 33, 17}, 3, P{3, 2, 1, true}, 3, 1, false});
  v.push_back({{2, 16, 33, 17}, 20, P{3, 1, 4, true}, 0, 2, true});
  v.push_back({{3, 115, 7, 5}, 33, P{1, 1, 1, true}, 4, 0, false});
  if (!quick) {
    v.push_back({{2, 16, 33, 17}, 20, P{3, 1, 2, false}, 1, 0, false});
    v.push_back({{1, 20, 33, 17}, 12, P{3, 2, 4, true}, 0, 0, true});
    v.push_back({{2, 9, 33, 17}, 6, P{3, 1, 16, true}, 0, 3, false});
    v.push_back({{2, 7, 13, 15}, 9, P{5, 1, 2, false}, 2, 2, true});
    v.push_back({{2, 115, 12, 12}, 128, P{3, 1, 1, true}, 0, 5, false});
    v.push_back({{2, 64, 24, 19}, 64, P{3, 1, 1, true}, 3, 0, true});
    v.push_back({{2, 66, 17, 17}, 130, P{3, 2, 1, true}, 1, 1, false});
    v.push_back({{2, 37, 21, 10}, 19, P{1, 1, 1, false}, 2, 2, true});
    v.push_back({{8, 70, 2, 2}, 24, P{3, 1, 16, true}, 0, 0, false});
    v.push_back({{4, 41, 4, 4}, 18, P{3, 1, 4, false}, 3, 0, true});
  }
  // Batch slices (as for packed operands past 64 MiB), forced by a small limit.
  // Packing budgets: 4096 bytes is under one sample (channel chunks of one block, whose
  // sums accumulate, bias first, LReLU last); 40000 fits two of the three samples.
  v.push_back({{3, 10, 13, 11}, 12, P{3, 1, 2, true}, 1, 2, true, false, 4096});
  v.push_back({{3, 10, 13, 11}, 12, P{3, 1, 1, true}, 0, 1, false, false, 40000});
  // A binding budget under one output channel: output-channel chunks of 16, samples one by
  // one (as for a wide concat tensor at full resolution).
  v.push_back({{2, 19, 13, 11}, 40, P{3, 1, 1, true}, 2, 1, true, false, 0, 2000});
  if (!quick) v.push_back({{3, 9, 13, 11}, 10, P{3, 2, 1, true}, 2, 0, false, false, 4096});
  // Inputs read through a mirror (a dense block's packed prefix), the blocks straddling the
  // pieces' boundaries; with a binding budget that chunks and slices the mirror's packing,
  // and a packing budget that slices the weight gradient's samples.
  v.push_back({{2, 19, 13, 11}, 12, P{3, 1, 1, true}, 0, 0, false, false, 0, 0, 13});
  v.push_back({{3, 27, 9, 14}, 16, P{3, 1, 2, false}, 1, 1, true, false, 0, 0, 5});
  v.push_back({{2, 10, 13, 11}, 8, P{3, 2, 1, true}, 0, 1, false, false, 0, 0, 6});
  v.push_back({{2, 20, 7, 9}, 17, P{1, 1, 1, true}, 2, 0, true, false, 0, 0, 4});
  v.push_back({{2, 21, 13, 11}, 40, P{3, 1, 1, true}, 2, 1, false, false, 0, 2000, 11});
  v.push_back({{3, 10, 13, 11}, 12, P{3, 1, 1, true}, 0, 1, true, false, 4096, 0, 3});
  // The conv kernel's 2-D grid (as past 65,535 workgroups), with rows of 3 and 7 workgroups
  // whose last row is partly past the end.
  v.push_back({{2, 19, 13, 11}, 20, P{3, 1, 1, true}, 1, 0, false, false, 0, 0, 0, 3});
  v.push_back({{3, 10, 17, 9}, 12, P{3, 2, 1, false}, 0, 1, true, false, 0, 0, 5, 7});
  // Grad-weight lanes taking 1 slot an iteration (the row-by-row loop where a row's 8 or
  // 16 column blocks fill the lanes, or 7 of 8: its last lane past the row's end reads x
  // and g as wide as 8 blocks) and 3 (a chunk's last iteration partly past its end),
  // stride 1 and 2, dilated.
  // Quick runs (conformance/harness.h) keep one member of each family of kernel variants
  // below: the variants are spec-constant paths of the same dispatches, and each one costs
  // a pipeline compile on lavapipe.
  for (int q : {1, 3}) {
    if (quick && q == 1) continue;
    Case a{{2, 19, 13, 16}, 20, P{3, 1, 1, true}, 1, 0, true};
    Case b{{3, 10, 17, 31}, 9, P{3, 2, 1, false}, 0, 1, false};
    Case d{{2, 9, 11, 21}, 12, P{3, 1, 2, true}, 0, 0, true};
    Case e{{2, 11, 9, 14}, 10, P{3, 1, 1, true}, 0, 1, true};
    for (Case* c : {&a, &b, &d, &e}) {
      c->gw_pieces = q;
      v.push_back(*c);
    }
  }
  // Widths of 32: the conv kernel's rows of 4 pixels (stride 1 and 2; 4 rows a lane from 8
  // rows up, a last row block partly past the end, 2 rows on smaller maps), its packing
  // read by grad-weight's 2 pixels a lane (a mirror; dy shared with grad-input).
  v.push_back({{2, 19, 9, 32}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13});
  v.push_back({{2, 5, 9, 64}, 9, P{3, 2, 1, false}, 0, 1, false});
  v.push_back({{2, 6, 19, 64}, 10, P{3, 2, 1, true}, 1, 0, true});
  // Widths that are multiples of 4 pack 4 pixels a fetch; the same cases 1 pixel a fetch
  // (the path of other widths), a mirror and dy * LReLU'(y) packing among them.
  for (bool pixel : {false, true}) {
    Case a{{2, 19, 9, 32}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13};
    Case b{{3, 11, 6, 8}, 10, P{3, 1, 2, true}, 2, 1, false};
    if (quick && !pixel) continue;
    a.pixel_pack = b.pixel_pack = pixel;
    if (pixel) v.push_back(a);
    v.push_back(b);
  }
  // Grad-weight with one kernel row a workgroup (every 3x3 stride-1 case above takes all
  // three): plain, dilated with partial chunks, through a mirror, and 1 slot a lane.
  {
    Case a{{2, 16, 33, 17}, 20, P{3, 1, 4, true}, 0, 2, true};
    Case b{{3, 10, 13, 11}, 12, P{3, 1, 1, true}, 0, 1, true, false, 4096, 0, 3};
    Case d{{2, 19, 13, 16}, 20, P{3, 1, 1, true}, 1, 0, true};
    d.gw_pieces = 1;
    for (Case* c : {&a, &b, &d}) {
      c->gw_row = true;
      v.push_back(*c);
      if (quick) break;
    }
  }
  // Grad-weight with one and with two output blocks a workgroup, whatever the device's
  // default: 3 blocks (the last pair's second missing), stride 2, through a mirror in sample
  // slices, dilated with one kernel row a workgroup, a 2 x 2 map (one chunk: direct).
  for (int blocks : {1, 2}) {
    Case a{{2, 16, 33, 17}, 20, P{3, 1, 1, true}, 0, 2, true};
    Case b{{3, 10, 17, 31}, 12, P{3, 2, 1, false}, 0, 1, false};
    Case d{{3, 10, 13, 11}, 12, P{3, 1, 1, true}, 0, 1, true, false, 4096, 0, 3};
    Case e{{2, 16, 33, 17}, 20, P{3, 1, 4, true}, 0, 2, true};
    Case f{{2, 20, 2, 2}, 24, P{3, 1, 1, true}, 1, 0, true};
    e.gw_row = true;
    for (Case* c : {&a, &b, &d, &e, &f}) {
      c->gw_blocks = blocks;
      v.push_back(*c);
      if (quick) break;
    }
  }
  // Grad-weight lanes on pairs of rows (even heights, dilation 1): a row's column blocks
  // not a multiple of 8 (the last iteration partly past the end), through a mirror, in
  // sample slices.
  v.push_back({{3, 20, 10, 14}, 12, P{3, 1, 1, true}, 1, 0, true});
  v.push_back({{2, 27, 8, 16}, 16, P{3, 1, 1, false}, 0, 1, true, false, 0, 0, 5});
  v.push_back({{3, 10, 12, 11}, 12, P{3, 1, 1, true}, 0, 1, false, false, 40000});
  for (int q : {3, 4}) {  // stacks of 3 and 4 rows (a height of 12)
    if (quick && q == 4) continue;
    Case c{{2, 12, 12, 10}, 10, P{3, 1, 1, true}, 1, 1, true};
    c.gw_pieces = q;
    v.push_back(c);
  }
  // Widths that are multiples of 4 (accumulating, through a view, stride 1 and 2, a lone
  // narrow output block, 1x1): a row's 4 outputs stored as one vec4 (the default); the same
  // pixel by pixel; and on the 4 x 2 tile (inference's), which takes no rows of 4.
  enum Variant { kVec4, kScalarStore, kRows2 };
  for (Variant var : {kVec4, kScalarStore, kRows2}) {
    for (Case c : {Case{{2, 19, 9, 32}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13},
                   Case{{2, 5, 9, 64}, 9, P{3, 2, 1, false}, 0, 1, true},
                   Case{{1, 6, 5, 16}, 3, P{3, 1, 1, false}, 0, 2, false},
                   Case{{3, 9, 4, 8}, 17, P{1, 1, 1, true}, 1, 1, true}}) {
      if (quick && (var == kVec4 || (var == kRows2 && c.p.stride != 2))) continue;
      c.scalar_store = var == kScalarStore;
      c.rows2 = var == kRows2;
      v.push_back(c);
    }
  }
  // Dilated convs read the rate from the push constants by default (every rate one
  // pipeline); the same with the rate a specialisation constant: rows and pixels of a lane
  // interleaved by the rate, partial row blocks, rates past the map, a 5x5 kernel.
  for (Case c : {Case{{2, 4, 7, 5}, 5, P{3, 1, 16, true}, 1, 1, true, true},
                 Case{{2, 16, 33, 17}, 20, P{3, 1, 4, true}, 0, 2, true},
                 Case{{2, 7, 13, 15}, 9, P{5, 1, 2, false}, 2, 2, true},
                 Case{{2, 9, 33, 17}, 6, P{3, 1, 8, true}, 0, 3, false}}) {
    if (quick && c.p.dilation != 4) continue;
    c.dil_spec = true;
    v.push_back(c);
  }
  // Whole blocks and rows (inference's tuning): a lone output block of 2, 5 and 12 channels
  // (2 M = 16 computed), a lone input block of 1 and 3 channels (8 multiplied, the padding's
  // zeros), and rows past a small map's end or a dilation near its height computed and not
  // stored; stride 1 and 2, 1x1 and 5x5, accumulating, through a view and a mirror.
  for (Case c : {Case{{2, 3, 7, 5}, 2, P{3, 1, 1, true}, 1, 1, true},
                 Case{{2, 1, 9, 11}, 5, P{3, 2, 1, false}, 0, 0, false},
                 Case{{2, 11, 3, 9}, 12, P{3, 1, 1, true}, 0, 2, true},
                 Case{{2, 6, 5, 6}, 7, P{3, 1, 2, true}, 1, 0, true},
                 Case{{3, 9, 6, 7}, 2, P{3, 1, 4, false}, 0, 1, false},
                 Case{{2, 20, 2, 2}, 12, P{3, 1, 2, true}, 0, 0, true},
                 Case{{2, 3, 9, 8}, 2, P{1, 1, 1, true}, 0, 0, false},
                 Case{{2, 5, 4, 3}, 6, P{5, 1, 1, true}, 0, 1, true},
                 Case{{2, 19, 5, 13}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13}}) {
    if (quick && c.x.c != 3 && c.cout != 12) continue;
    c.whole = true;
    v.push_back(c);
  }
  // One-pair inference's tuning: rate-1 3x3 stride-1 convs read the rate from the push
  // constants like the dilated ones (no vec4 stores): aligned and odd widths, a lone block,
  // accumulating through a view, a mirror, with inference's whole blocks; a stride-2 and a
  // dilated conv beside them keep their own paths.
  for (Case c : {Case{{2, 4, 7, 5}, 5, P{3, 1, 1, true}, 1, 1, true, true},
                 Case{{2, 16, 16, 32}, 16, P{3, 1, 1, true}, 0, 0, true},
                 Case{{2, 11, 12, 9}, 12, P{3, 1, 1, false}, 2, 1, true, true},
                 Case{{2, 19, 8, 16}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13},
                 Case{{2, 9, 10, 12}, 6, P{3, 2, 1, true}, 0, 0, false},
                 Case{{2, 9, 33, 17}, 6, P{3, 1, 4, true}, 0, 0, false}}) {
    if (quick && c.x.c != 16) continue;
    c.rate1_shared = true;
    c.whole = c.x.c != 11;
    v.push_back(c);
  }
  // Small planes packed by the 2-D grid (the flat range is the default there): 1 and 4
  // pixels a fetch, a mirror, stride 2 (grad-input's zero-inserted packing), dilated.
  for (Case c : {Case{{2, 19, 9, 32}, 12, P{3, 1, 1, true}, 1, 0, true, false, 0, 0, 13},
                 Case{{3, 11, 6, 8}, 10, P{3, 1, 2, true}, 2, 1, false},
                 Case{{3, 10, 17, 31}, 9, P{3, 2, 1, false}, 0, 1, false},
                 Case{{2, 7, 5, 3}, 6, P{3, 1, 1, true}, 1, 1, true}}) {
    c.grid_pack = true;
    // Quick: one plane a fetch width (4 pixels at width 32, 1 pixel at width 31).
    if (quick && c.x.w != 32 && c.x.w != 31) continue;
    v.push_back(c);
  }
  // N*H*W = 73,728 > 65,535 terms per weight: an unsplit reduction would be cut short.
  v.push_back({{2, 3, 192, 192}, 4, P{3, 1, 1, true}, 1, 0, true});
  // Dilations past the map (the context network's 2, 4, 8, 16 on the coarse levels' 1 x 1
  // to 4 x 4 maps): every tap but the centre falls outside.
  v.push_back({{2, 20, 2, 2}, 12, P{3, 1, 2, true}, 0, 0, true});
  v.push_back({{2, 20, 1, 1}, 12, P{3, 1, 4, true}, 0, 0, true});
  v.push_back({{2, 20, 3, 3}, 8, P{3, 1, 8, true}, 0, 0, true});
  v.push_back({{2, 20, 2, 2}, 12, P{3, 1, 16, true}, 0, 0, true});
  v.push_back({{4, 30, 2, 3}, 16, P{3, 1, 2, true}, 0, 0, true});
  v.push_back({{2, 20, 4, 4}, 12, P{3, 1, 2, true}, 0, 0, true});
  return v;
}

// Finite-difference check of the reference backward: f = sum(forward(x, w, b) * g).
void check_reference(SuiteRun& run, const Case& c, const ref::RefTensor& x, const ref::RefTensor& w,
                     const ref::RefTensor& b, const ref::RefTensor& g) {
  const ref::ConvSpec sp = spec(c.p);
  ref::RefTensor y = ref::conv2d_forward(x, w, b, sp);
  ref::RefTensor dx = ref::conv2d_grad_input(g, y, w, x.s, sp), dw, db;
  ref::conv2d_grad_weight(g, y, x, sp, dw, db);
  auto f_x = [&](const std::vector<double>& v) {
    ref::RefTensor t = x;
    t.d = v;
    return ref::dot(ref::conv2d_forward(t, w, b, sp).d, g.d);
  };
  auto f_w = [&](const std::vector<double>& v) {
    ref::RefTensor t = w;
    t.d = v;
    return ref::dot(ref::conv2d_forward(x, t, b, sp).d, g.d);
  };
  auto f_b = [&](const std::vector<double>& v) {
    ref::RefTensor t = b;
    t.d = v;
    return ref::dot(ref::conv2d_forward(x, w, t, sp).d, g.d);
  };
  const std::string shape = describe(c);
  run.record("conv2d", "grad_input (ref vs fd)", shape,
             ref::fd_error(dx.d, ref::finite_difference(f_x, x.d)), 1e-6);
  run.record("conv2d", "grad_weight (ref vs fd)", shape,
             ref::fd_error(dw.d, ref::finite_difference(f_w, w.d)), 1e-6);
  run.record("conv2d", "grad_bias (ref vs fd)", shape,
             ref::fd_error(db.d, ref::finite_difference(f_b, b.d)), 1e-6);
}

// The channels around a view (padded by the harness with 12345) must stay untouched.
double neighbours_error(SuiteRun& run, const Tensor& view, int pad_c, bool acc) {
  if (pad_c == 0 || acc) return 0.0;  // acc: neighbours hold NaN-padded inputs, not 12345
  const Shape s = view.shape();
  Tensor whole(view.buffer(), view.offset() - 4 * uint64_t(pad_c) * view.cstride(),
               Shape{s.n, s.c + 2 * pad_c, s.h, s.w});
  std::vector<float> v = run.read(whole);
  double err = 0;
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < s.c + 2 * pad_c; ++c) {
      if (c >= pad_c && c < pad_c + s.c) continue;
      for (int64_t i = 0; i < s.hw(); ++i) {
        float x = v[(size_t(n) * (s.c + 2 * pad_c) + c) * s.hw() + i];
        if (!(x == 12345.0f)) err = std::numeric_limits<double>::infinity();
      }
    }
  return err;
}

// Sets a test hook (a setter returning the previous value) for one scope; 0 leaves it alone.
template <class T>
class HookGuard {
 public:
  HookGuard(T (*set)(T), T value) : HookGuard(set, value, value != 0) {}
  // Sets `value` only when `active` (a bool switch turned off for a case).
  HookGuard(T (*set)(T), T value, bool active) : set_(set), active_(active) {
    if (active_) old_ = set_(value);
  }
  ~HookGuard() {
    if (active_) set_(old_);
  }
  HookGuard(const HookGuard&) = delete;
  HookGuard& operator=(const HookGuard&) = delete;

 private:
  T (*set_)(T);
  bool active_;
  T old_{};
};

void run_case(SuiteRun& run, const Case& c) {
  Context& ctx = run.ctx();
  // The case's test hooks, each restored however the case ends (0: left alone).
  const HookGuard<uint64_t> binding_limit(ops::set_binding_limit_for_tests, c.max_binding);
  // The context's tuning with the case's variant (0 / false: left as chosen).
  ops::Conv2dTuning t = ops::conv2d_tuning(ctx);
  if (c.max_packed) t.max_packed_bytes = c.max_packed;
  if (c.max_grid_x) t.max_grid_x = c.max_grid_x;
  if (c.gw_pieces) t.gw_pieces = c.gw_pieces;
  if (c.pixel_pack) t.pack_vec4 = false;
  if (c.gw_row) t.gw_all_rows = false;
  if (c.gw_blocks) t.gw_blocks = c.gw_blocks;
  if (c.grid_pack) t.pack_flat = false;
  if (c.scalar_store) t.conv_vec4_store = false;
  if (c.dil_spec) t.dil_shared = false;
  if (c.rows2) t.rows4 = false;
  if (c.whole) t.partial_blocks = t.fit_rows = false;
  if (c.rate1_shared) t.dil_shared_rate1 = true;
  const ref::ConvSpec sp = spec(c.p);
  const Shape ws{c.cout, c.x.c, c.p.k, c.p.k}, bs{1, c.cout, 1, 1};
  const Shape ys{c.x.n, c.cout, sp.out_size(c.x.h), sp.out_size(c.x.w)};
  // Weights scaled like the Kaiming init so activations stay O(1).
  const double ws_scale = std::sqrt(3.0 / (c.x.c * c.p.k * c.p.k));
  ref::RefTensor x = run.rng().tensor(c.x), w = run.rng().tensor(ws, -ws_scale, ws_scale);
  ref::RefTensor b = run.rng().tensor(bs, -0.5, 0.5), dy = run.rng().tensor(ys);
  if (c.fd) check_reference(run, c, x, w, b, dy);

  ref::RefTensor y = ref::conv2d_forward(x, w, b, sp);
  ref::RefTensor yf = ref::RefTensor::from_float(ys, y.to_float());  // what the GPU reads
  ref::RefTensor dx = ref::conv2d_grad_input(dy, yf, w, c.x, sp), dw, db;
  ref::conv2d_grad_weight(dy, yf, x, sp, dw, db);
  ref::RefTensor dx0, dw0, db0;
  if (c.acc) {
    dx0 = run.rng().tensor(c.x);
    dw0 = run.rng().tensor(ws);
    db0 = run.rng().tensor(bs);
    for (size_t i = 0; i < dx.d.size(); ++i) dx.d[i] += dx0.d[i];
    for (size_t i = 0; i < dw.d.size(); ++i) dw.d[i] += dw0.d[i];
    for (size_t i = 0; i < db.d.size(); ++i) db.d[i] += db0.d[i];
  }

  // With a mirror: x is a channel prefix of X (x, then c.mirror random channels).
  ref::RefTensor X = x;
  if (c.mirror) {
    const ref::RefTensor extra = run.rng().tensor(Shape{c.x.n, c.mirror, c.x.h, c.x.w});
    X = ref::RefTensor(Shape{c.x.n, c.x.c + c.mirror, c.x.h, c.x.w});
    for (int n = 0; n < c.x.n; ++n)
      for (int ch = 0; ch < X.s.c; ++ch)
        for (int yy = 0; yy < c.x.h; ++yy)
          for (int xx = 0; xx < c.x.w; ++xx)
            X.at(n, ch, yy, xx) =
                ch < c.x.c ? x.at(n, ch, yy, xx) : extra.at(n, ch - c.x.c, yy, xx);
  }
  const std::optional<Shape> ms =
      c.mirror ? ops::conv2d_mirror_shape(ctx, X.s, c.p, t) : std::optional<Shape>{};
  if (c.mirror && !ms) {  // only devices without the blocked kernels
    run.record("conv2d", "mirror (not supported here)", describe(c), 0.0);
    return;
  }
  Tensor tX = run.input(X, c.pad_x), tw = run.input(w), tb = run.input(b);
  Tensor tx = tX.channels(0, c.x.c);
  Tensor tm = ms ? run.output(*ms) : Tensor{};  // NaN-poisoned: every block read is written
  Tensor ty = run.output(ys, c.pad_y);
  Tensor tyf = run.input(yf, c.pad_y), tdy = run.input(dy, c.pad_y);
  Tensor tdx = c.acc ? run.input(dx0, c.pad_x) : run.output(c.x, c.pad_x);
  Tensor tdw = c.acc ? run.input(dw0) : run.output(ws);
  Tensor tdb = c.acc ? run.input(db0) : run.output(bs);
  size_t scratch_n = ops::conv2d_grad_weight_scratch_floats(c.x, c.cout, c.p, t, ms.has_value());
  Tensor scratch = run.output(Shape{1, 1, 1, int(scratch_n)});

  Tensor fscratch = run.output(
      Shape{1, 1, 1, int(ops::conv2d_forward_scratch_floats(c.x, c.cout, c.p, t, ms.has_value()))});
  Tensor iscratch =
      run.output(Shape{1, 1, 1, int(ops::conv2d_grad_input_scratch_floats(c.x, c.cout, c.p, t))});
  Recorder rec(ctx);
  if (ms) {
    const int a = c.x.c / 2;
    ops::conv2d_pack_mirror(rec, tX, 0, a, tm, c.p, t);
    ops::conv2d_pack_mirror(rec, tX, a, c.x.c, tm, c.p, t);
  }
  ops::conv2d_forward(rec, tx, tw, tb, ty, c.p, t, fscratch, tm);
  if (ms) ops::conv2d_pack_mirror(rec, tX, c.x.c, X.s.c, tm, c.p, t);
  ops::conv2d_grad_input(rec, tdy, tyf, tw, tdx, c.p, t, c.acc, iscratch);
  ops::conv2d_grad_weight(rec, tdy, tyf, tx, tdw, tdb, c.p, t, c.acc, scratch, tm);
  rec.run();

  // The fused backward (conv2d_backward: dy packed once for both passes where it can be)
  // into fresh outputs.
  Tensor tdx2 = c.acc ? run.input(dx0, c.pad_x) : run.output(c.x, c.pad_x);
  Tensor tdw2 = c.acc ? run.input(dw0) : run.output(ws);
  Tensor tdb2 = c.acc ? run.input(db0) : run.output(bs);
  Tensor bscratch = run.output(Shape{
      1, 1, 1, int(ops::conv2d_backward_scratch_floats(c.x, c.cout, c.p, t, ms.has_value()))});
  Recorder rec2(ctx);
  ops::conv2d_backward(rec2, tdy, tyf, tx, tw, tdx2, tdw2, tdb2, c.p, t, c.acc, c.acc, bscratch,
                       tm);
  rec2.run();

  const std::string shape = describe(c);
  run.record("conv2d", "backward dx", shape, ref::rel_error(run.read(tdx2), dx.d));
  run.record("conv2d", "backward dw", shape, ref::rel_error(run.read(tdw2), dw.d));
  run.record("conv2d", "backward db", shape, ref::rel_error(run.read(tdb2), db.d));
  run.record("conv2d", "forward", shape, ref::rel_error(run.read(ty), y.d));
  run.record("conv2d", "grad_input", shape, ref::rel_error(run.read(tdx), dx.d));
  run.record("conv2d", "grad_weight", shape, ref::rel_error(run.read(tdw), dw.d));
  run.record("conv2d", "grad_bias", shape, ref::rel_error(run.read(tdb), db.d));
  if (c.pad_y)
    run.record("conv2d", "forward (view neighbours)", shape,
               neighbours_error(run, ty, c.pad_y, false), 0.0);
  if (c.pad_x && !c.acc)
    run.record("conv2d", "grad_input (view neighbours)", shape,
               neighbours_error(run, tdx, c.pad_x, c.acc), 0.0);
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(conv2d) {
  for (const Case& c : cases(run.quick())) run_case(run, c);
}

}  // namespace occ::conf

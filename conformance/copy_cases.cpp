// Conformance: copy between views, replicate padding, crop and the general window, with
// their backward.
#include <fmt/format.h>

#include <string>
#include <vector>

#include "conformance/harness.h"
#include "engine/ops/copy.h"
#include "engine/runtime/recorder.h"
#include "reference/copy_ref.h"

namespace occ::conf {
namespace {

enum class Kind { Copy, Pad, Crop, Window };
struct Case {
  Kind kind;
  Shape in;
  int out_h, out_w, y0, x0;
  double lo = -1;  // input range [lo, 1]
};
const char* name(Kind k) {
  switch (k) {
    case Kind::Copy:
      return "copy";
    case Kind::Pad:
      return "pad_replicate";
    case Kind::Crop:
      return "crop";
    default:
      return "window";
  }
}

std::vector<Case> cases(bool quick) {
  std::vector<Case> all = {
      {Kind::Copy, {1, 1, 1, 1}, 1, 1, 0, 0},
      {Kind::Copy, {2, 3, 7, 5}, 7, 5, 0, 0},
      {Kind::Copy, {2, 81, 33, 17}, 33, 17, 0, 0},
      {Kind::Pad, {1, 1, 1, 1}, 1, 1, 0, 0},
      {Kind::Pad, {1, 2, 1, 1}, 7, 5, 0, 0},
      {Kind::Pad, {2, 3, 7, 5}, 64, 64, 0, 0},
      {Kind::Pad, {2, 3, 33, 17}, 64, 64, 0, 0},
      {Kind::Pad, {1, 3, 3, 3}, 3, 8, 0, 0},  // columns only
      {Kind::Pad, {3, 2, 50, 70}, 64, 128, 0, 0},
      // One pixel padded to 199 x 199: its gradient sums 39,601 values in one invocation
      // (rows of 199, then 199 row sums: error <= 398 * 2^-24 * sum|dy| = 2.4e-5 of the
      // result for dy in [0, 1]).
      {Kind::Pad, {1, 1, 1, 1}, 199, 199, 0, 0, 0.0},
      {Kind::Crop, {1, 1, 1, 1}, 1, 1, 0, 0},
      {Kind::Crop, {2, 3, 64, 64}, 33, 17, 0, 0},
      {Kind::Crop, {2, 5, 64, 64}, 7, 5, 20, 41},
      {Kind::Crop, {1, 2, 33, 17}, 33, 17, 0, 0},
      {Kind::Window, {2, 3, 7, 5}, 12, 9, -2, -3},  // replicated on every side
      {Kind::Window, {1, 2, 33, 17}, 20, 30, 10, -4},
  };
  if (!quick) return all;
  return {all[1], all[4], all[5], all[7], all[9], all[12], all[14]};
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(copy) {
  Context& ctx = run.ctx();
  int k = 0;
  for (const Case& c : cases(run.quick())) {
    Shape out{c.in.n, c.in.c, c.out_h, c.out_w};
    int pad = (k % 2) ? 2 : 0;  // channel-slice views in and out every other case
    bool acc = (k % 3) == 2;
    ++k;
    std::string shape = fmt::format("{}->{}x{} at ({},{}){}{}", c.in.str(), c.out_h, c.out_w, c.y0,
                                    c.x0, pad ? " view" : "", acc ? " acc" : "");
    ref::RefTensor x = run.rng().tensor(c.in, c.lo, 1), g = run.rng().tensor(out, c.lo, 1);
    ref::RefTensor y0 = run.rng().tensor(out), d0 = run.rng().tensor(c.in);
    ref::RefTensor y = ref::window(x, out, c.y0, c.x0);
    ref::RefTensor dx = ref::window_backward(g, c.in, c.y0, c.x0);
    if (c.in.numel() <= 4096) {
      auto f = [&](const std::vector<double>& v) {
        ref::RefTensor t(c.in);
        t.d = v;
        return ref::dot(ref::window(t, out, c.y0, c.x0).d, g.d);
      };
      run.record(name(c.kind), "ref fd", shape,
                 ref::fd_error(dx.d, ref::finite_difference(f, x.d, 1e-6, 200)), 1e-6);
    }
    Tensor tx = run.input(x, pad), tg = run.input(g, pad);
    // Only copy and window take accumulate on the forward.
    bool fwd_acc = acc && (c.kind == Kind::Copy || c.kind == Kind::Window);
    Tensor ty = fwd_acc ? run.input(y0, pad) : run.output(out, pad);
    Tensor tdx = acc ? run.input(d0, pad) : run.output(c.in, pad);
    Recorder rec(ctx);
    switch (c.kind) {
      case Kind::Copy:
        ops::copy(rec, tx, ty, fwd_acc);
        ops::copy(rec, tg, tdx, acc);  // copy's backward is a copy
        break;
      case Kind::Pad:
        ops::pad_replicate(rec, tx, ty);
        ops::pad_replicate_backward(rec, tg, tdx, acc);
        break;
      case Kind::Crop:
        ops::crop(rec, tx, ty, c.y0, c.x0);
        ops::crop_backward(rec, tg, tdx, acc, c.y0, c.x0);
        break;
      case Kind::Window:
        ops::window(rec, tx, ty, c.y0, c.x0, fwd_acc);
        ops::window_backward(rec, tg, tdx, c.y0, c.x0, acc);
        break;
    }
    rec.run();
    if (fwd_acc)
      for (size_t i = 0; i < y.d.size(); ++i) y.d[i] += y0.d[i];
    if (acc)
      for (size_t i = 0; i < dx.d.size(); ++i) dx.d[i] += d0.d[i];
    // Copies are exact; accumulating adds one float rounding (<= 2^-24 of the result).
    run.record(name(c.kind), "forward", shape, ref::rel_error(run.read(ty), y.d),
               fwd_acc ? 1e-7 : 0.0);
    // Backward: exact where each dx pixel has one source (copy, crop); replicated edges sum
    // runs of dy (row sums, then the rows): the default 1e-4, except the one-pixel case
    // argued above.
    bool summed = c.kind == Kind::Pad || c.kind == Kind::Window;
    double tol = summed ? (c.lo == 0.0 ? 2.5e-5 : 1e-4) : (acc ? 1e-7 : 0.0);
    run.record(name(c.kind), "backward", shape, ref::rel_error(run.read(tdx), dx.d), tol);
  }
}

}  // namespace occ::conf

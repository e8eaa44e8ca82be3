// Conformance: bilinear resize (half-pixel centres, any factor, flow mode, cropped outputs)
// and its backward, against the double reference (reference/resize_ref.h) and against a
// table PyTorch produced (reference/resize_torch_table.inc).
#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

#include "conformance/harness.h"
#include "engine/ops/resize.h"
#include "engine/runtime/recorder.h"
#include "reference/resize_ref.h"

namespace occ::conf {
namespace {

struct TorchCase {
  const char* name;
  int in_h, in_w;
  bool by_scale;  // a, b are scale factors (else the output size of the uncropped resize)
  double a, b;
  int out_h, out_w;  // the (cropped) output compared
  std::vector<double> forward, grad_input;
};
const std::vector<TorchCase>& torch_cases() {
  static const std::vector<TorchCase> cases = {
#include "reference/resize_torch_table.inc"
  };
  return cases;
}
// The fixed inputs of reference/scripts/resize_torch_table.py: ((i * a + b) % m) / m - 0.5.
ref::RefTensor pattern(Shape s, int a, int b, int m) {
  ref::RefTensor t(s);
  for (size_t i = 0; i < t.d.size(); ++i) t.d[i] = double((int64_t(i) * a + b) % m) / m - 0.5;
  return t;
}

struct Case {
  Shape in;
  int out_h, out_w;
  ops::ResizeScale scale;  // {0, 0}: from the sizes
  bool flow;
};

std::vector<Case> cases(bool quick) {
  std::vector<Case> all = {
      {{1, 1, 1, 1}, 1, 1, {}, false},            // identity
      {{1, 3, 1, 1}, 2, 2, {}, false},            // up2 of a single pixel
      {{2, 2, 7, 5}, 14, 10, {}, true},           // up2, flow, batch 2
      {{1, 2, 7, 5}, 28, 20, {4, 4}, true},       // up4, flow
      {{3, 5, 33, 17}, 17, 9, {}, false},         // downsampling, non-integer ratio
      {{1, 3, 33, 17}, 66, 34, {2, 2}, false},    // up2 of an odd map
      {{2, 2, 3, 3}, 5, 5, {2, 2}, true},         // SPEC §2.4: up2 of ceil(5/2), crop to 5 x 5
      {{1, 2, 5, 3}, 9, 5, {2, 2}, true},         // the same, crop of 10 x 6 to 9 x 5
      {{2, 3, 7, 5}, 10, 3, {1.5, 0.75}, false},  // scale factors, mixed up/down
      {{1, 7, 6, 9}, 3, 3, {}, false},            // downsampling by 2 and 3
      {{1, 2, 13, 11}, 13, 11, {}, true},         // same size: copy
      {{1, 1, 2, 3}, 64, 96, {32, 32}, false},    // large factor: long gather windows
      {{1, 1, 1, 1}, 64, 64, {64, 64}, false},    // the largest factor
      {{1, 2, 2, 3}, 128, 192, {64, 64}, false},  // windows too long for 8 pixels an invocation
      {{1, 2, 2, 2}, 7, 9, {2, 2}, true},         // output past the up2 size: edge replicated
      {{4, 2, 10, 10}, 40, 40, {4, 4}, true},     // up4, batch 4
  };
  if (!quick) return all;
  return {all[0], all[2], all[3], all[4], all[6], all[8], all[13]};
}

double factor(const ops::ResizeScale& s, bool y, int in, int out) {
  double f = y ? s.y : s.x;
  return f > 0 ? f : double(out) / in;
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(resize) {
  Context& ctx = run.ctx();

  // PyTorch's own numbers: the reference and the shader both match them. PyTorch computes
  // in float32 (|values| <= 0.5, a handful of roundings each), the reference in double:
  // they agree to a few float ulps, so 1e-6 relative.
  for (const TorchCase& tc : torch_cases()) {
    Shape in{1, 1, tc.in_h, tc.in_w}, out{1, 1, tc.out_h, tc.out_w};
    ops::ResizeScale sc = tc.by_scale ? ops::ResizeScale{tc.a, tc.b}
                                      : ops::ResizeScale{tc.a / tc.in_h, tc.b / tc.in_w};
    ref::RefTensor x = pattern(in, 37, 5, 17), g = pattern(out, 29, 3, 13);
    ref::RefTensor y = ref::resize(x, out, sc.y, sc.x, false);
    ref::RefTensor dx = ref::resize_backward(g, in, sc.y, sc.x, false);
    run.record("resize", "ref=torch fwd", tc.name, ref::rel_error(y.d, tc.forward), 1e-6);
    run.record("resize", "ref=torch bwd", tc.name, ref::rel_error(dx.d, tc.grad_input), 1e-6);
    Tensor tx = run.input(x), tg = run.input(g);
    Tensor ty = run.output(out), tdx = run.output(in);
    Recorder rec(ctx);
    if (tc.by_scale) {
      ops::resize(rec, tx, ty, false, sc);
      ops::resize_backward(rec, tg, tdx, false, false, sc);
    } else {  // by size: the factors come from the shapes, as F.interpolate(size=...)
      ops::resize(rec, tx, ty);
      ops::resize_backward(rec, tg, tdx, false);
    }
    rec.run();
    run.record("resize", "gpu=torch fwd", tc.name, ref::rel_error(run.read(ty), tc.forward), 1e-6);
    run.record("resize", "gpu=torch bwd", tc.name, ref::rel_error(run.read(tdx), tc.grad_input),
               1e-6);
  }

  int k = 0;
  for (const Case& c : cases(run.quick())) {
    Shape out{c.in.n, c.in.c, c.out_h, c.out_w};
    double fy = factor(c.scale, true, c.in.h, c.out_h),
           fx = factor(c.scale, false, c.in.w, c.out_w);
    int pad = (k % 2) ? 2 : 0;  // every other case on channel-slice views (input and output)
    bool acc = (k % 3) == 1;
    ++k;
    std::string shape =
        fmt::format("{}->{}x{} f={:.3g}x{:.3g}{}{}{}", c.in.str(), c.out_h, c.out_w, fy, fx,
                    c.flow ? " flow" : "", pad ? " view" : "", acc ? " acc" : "");
    ref::RefTensor x = run.rng().tensor(c.in), g = run.rng().tensor(out);
    ref::RefTensor d0 = run.rng().tensor(c.in);
    ref::RefTensor y = ref::resize(x, out, fy, fx, c.flow);
    ref::RefTensor dx = ref::resize_backward(g, c.in, fy, fx, c.flow);

    // The reference backward against central differences of sum(resize(x) * g).
    if (c.in.numel() <= 4096) {
      auto f = [&](const std::vector<double>& v) {
        ref::RefTensor t(c.in);
        t.d = v;
        return ref::dot(ref::resize(t, out, fy, fx, c.flow).d, g.d);
      };
      run.record("resize", "ref fd", shape,
                 ref::fd_error(dx.d, ref::finite_difference(f, x.d, 1e-6, 200)), 1e-6);
    }

    Tensor tx = run.input(x, pad), tg = run.input(g, pad);
    Tensor ty = run.output(out, pad);
    Tensor tdx = acc ? run.input(d0, pad) : run.output(c.in, pad);
    Recorder rec(ctx);
    ops::resize(rec, tx, ty, c.flow, c.scale);
    ops::resize_backward(rec, tg, tdx, acc, c.flow, c.scale);
    rec.run();
    if (acc)
      for (size_t i = 0; i < dx.d.size(); ++i) dx.d[i] += d0.d[i];
    run.record("resize", "forward", shape, ref::rel_error(run.read(ty), y.d));
    run.record("resize", "backward", shape, ref::rel_error(run.read(tdx), dx.d));
  }
}

}  // namespace occ::conf

// Conformance: axpby / scale / multiply (broadcast mask) / fill, on views and odd shapes.
#include <fmt/format.h>

#include <cmath>

#include "conformance/harness.h"
#include "engine/ops/elementwise.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/recorder.h"

namespace occ::conf {
namespace {

std::vector<Shape> shapes(bool quick) {
  // Planes under 1,024 pixels take axpby's flat range, larger ones its 2-D grid (33 x 33).
  if (quick) return {{1, 1, 1, 1}, {2, 3, 7, 5}, {2, 2, 33, 33}};
  return {{1, 1, 1, 1},  {1, 3, 7, 5},    {2, 5, 33, 17},
          {3, 2, 1, 64}, {1, 81, 20, 24}, {2, 3, 33, 33}};
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(elementwise) {
  Context& ctx = run.ctx();
  for (Shape s : shapes(run.quick())) {
    for (int pad : {0, 2}) {
      for (bool acc : {false, true}) {
        for (int bc : {s.c, 1}) {
          ref::RefTensor a = run.rng().tensor(s), b = run.rng().tensor({s.n, bc, s.h, s.w});
          ref::RefTensor y0 = run.rng().tensor(s);
          double alpha = 0.75, beta = -1.5;
          Tensor ta = run.input(a, pad), tb = run.input(b, pad);
          Tensor ty1 = acc ? run.input(y0, pad) : run.output(s, pad);
          Tensor ty2 = acc ? run.input(y0, pad) : run.output(s, pad);
          Recorder rec(ctx);
          ops::axpby(rec, ta, float(alpha), tb, float(beta), ty1, acc);
          ops::multiply(rec, ta, tb, ty2, float(alpha), acc);
          rec.run();
          ref::RefTensor r1(s), r2(s);
          for (int n = 0; n < s.n; ++n)
            for (int c = 0; c < s.c; ++c)
              for (int y = 0; y < s.h; ++y)
                for (int x = 0; x < s.w; ++x) {
                  double bv = b.at(n, bc == 1 ? 0 : c, y, x), base = acc ? y0.at(n, c, y, x) : 0;
                  r1.at(n, c, y, x) = base + alpha * a.at(n, c, y, x) + beta * bv;
                  r2.at(n, c, y, x) = base + alpha * a.at(n, c, y, x) * bv;
                }
          std::string shape =
              fmt::format("{} b_c={}{}{}", s.str(), bc, pad ? " view" : "", acc ? " acc" : "");
          run.record("axpby", "forward", shape, ref::rel_error(run.read(ty1), r1.d), 1e-6);
          run.record("multiply", "forward", shape, ref::rel_error(run.read(ty2), r2.d), 1e-6);
        }
      }
    }
    // With a binding budget under one sample the ops launch sample by sample (as for a
    // wide concat tensor at full resolution): same results.
    if (s.n > 1) {
      ref::RefTensor a = run.rng().tensor(s), b = run.rng().tensor(s), y0 = run.rng().tensor(s);
      Tensor ta = run.input(a, 2), tb = run.input(b, 1), ty = run.input(y0, 2);
      const uint64_t old = ops::set_binding_limit_for_tests(64);
      Recorder rec(ctx);
      ops::axpby(rec, ta, 0.5f, tb, 2.0f, ty, true);
      ops::set_binding_limit_for_tests(old);
      rec.run();
      ref::RefTensor r(s);
      for (size_t i = 0; i < r.d.size(); ++i) r.d[i] = y0.d[i] + 0.5 * a.d[i] + 2.0 * b.d[i];
      run.record("axpby", "forward", s.str() + " view acc sliced",
                 ref::rel_error(run.read(ty), r.d), 1e-6);
    }
    // fill on a view must leave the neighbouring channels alone.
    Tensor t = run.output(s, 1);
    Recorder rec(ctx);
    ops::fill(rec, t, 2.5f);
    rec.run();
    run.record("fill", "forward", s.str() + " view",
               ref::rel_error(run.read(t), std::vector<double>(s.numel(), 2.5)), 0.0);
  }
}

}  // namespace occ::conf

// Conformance: 2x2 average pooling (floor output size) and its backward.
#include <fmt/format.h>

#include <string>
#include <vector>

#include "conformance/harness.h"
#include "engine/ops/pool.h"
#include "engine/runtime/recorder.h"
#include "reference/pool_ref.h"

namespace occ::conf {

OCCFLOW_CONFORMANCE_SUITE(pool) {
  Context& ctx = run.ctx();
  std::vector<Shape> shapes = {{1, 1, 2, 2},   {1, 3, 3, 3},   {2, 3, 7, 5},
                               {1, 5, 33, 17}, {3, 2, 64, 64}, {2, 3, 320, 320}};
  if (run.quick()) shapes = {{1, 1, 2, 2}, {2, 3, 7, 5}, {1, 5, 33, 17}};
  int k = 0;
  for (Shape s : shapes) {
    for (int pad : {0, 1}) {
      bool acc = (k++ % 2) == 1;
      Shape os = ops::avgpool2x2_shape(s);
      std::string shape = fmt::format("{}{}{}", s.str(), pad ? " view" : "", acc ? " acc" : "");
      ref::RefTensor x = run.rng().tensor(s), g = run.rng().tensor(os), d0 = run.rng().tensor(s);
      ref::RefTensor y = ref::avgpool2x2(x), dx = ref::avgpool2x2_backward(g, s);
      if (s.numel() <= 4096) {
        auto f = [&](const std::vector<double>& v) {
          ref::RefTensor t(s);
          t.d = v;
          return ref::dot(ref::avgpool2x2(t).d, g.d);
        };
        run.record("avgpool2x2", "ref fd", shape,
                   ref::fd_error(dx.d, ref::finite_difference(f, x.d, 1e-6, 200)), 1e-6);
      }
      Tensor tx = run.input(x, pad), tg = run.input(g, pad), ty = run.output(os, pad);
      Tensor tdx = acc ? run.input(d0, pad) : run.output(s, pad);
      Recorder rec(ctx);
      ops::avgpool2x2(rec, tx, ty);
      ops::avgpool2x2_backward(rec, tg, tdx, acc);
      rec.run();
      if (acc)
        for (size_t i = 0; i < dx.d.size(); ++i) dx.d[i] += d0.d[i];
      // Four additions and an exact * 0.25 in float: within a few ulps.
      run.record("avgpool2x2", "forward", shape, ref::rel_error(run.read(ty), y.d), 1e-6);
      run.record("avgpool2x2", "backward", shape, ref::rel_error(run.read(tdx), dx.d), 1e-6);
    }
  }
}

}  // namespace occ::conf

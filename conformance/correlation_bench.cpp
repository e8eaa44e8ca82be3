// Bench: the cost volume at decoder shapes (r = 4, 81 channels, fused LReLU), batch 4 with
// both flow directions batched (N = 8): forward and backward (both feature gradients, one
// dispatch). FLOPs count 2 per multiply-add of the (1/C) sum; backward does two of them.
#include "conformance/bench.h"
#include "engine/ops/correlation.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(correlation) {
  const int r = 4, d = 2 * r + 1;
  struct S {
    int c, h, w;
  };
  for (S sh : {S{64, 40, 40}, S{32, 80, 80}, S{196, 5, 5}}) {
    Shape s{8, sh.c, sh.h, sh.w}, vs{8, d * d, sh.h, sh.w};
    Tensor fa = run.arena().tensor(s), fb = run.arena().tensor(s), y = run.arena().tensor(vs);
    Tensor dy = run.arena().tensor(vs), dfa = run.arena().tensor(s), dfb = run.arena().tensor(s);
    fill(run.ctx(), fa, 0.5f);
    fill(run.ctx(), fb, -0.25f);
    fill(run.ctx(), dy, 1.0f);
    nlohmann::json p = {{"batch", s.n}, {"c", s.c}, {"h", s.h}, {"w", s.w}, {"radius", r}};
    const double macs = double(d * d) * s.numel();
    {
      Recorder rec(run.ctx());
      ops::correlation_forward(rec, fa, fb, y, r, true);
      run.add("correlation", "forward", p, run.time(rec), 2 * macs,
              4.0 * (2 * s.numel() + vs.numel()));
    }
    {
      Recorder rec(run.ctx());
      ops::correlation_backward(rec, dy, y, fa, fb, dfa, dfb, r, true, false);
      run.add("correlation", "backward", p, run.time(rec), 4 * macs,
              4.0 * (4 * s.numel() + 2 * vs.numel()));
    }
  }
}

}  // namespace occ::conf

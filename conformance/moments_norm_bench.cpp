// Bench: the correlation's feature normalisation at decoder shapes (both flow directions
// batched, N = 8; lite's 1/4 and 1/16 levels at 128 x 128 and paper's 1/4 level at
// 320 x 320): forward (moments + apply) and backward (sums + apply).
#include "conformance/bench.h"
#include "engine/ops/moments_norm.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(moments_norm) {
  struct S {
    int n, c, h, w;
  };
  for (S sh : {S{8, 48, 32, 32}, S{8, 96, 8, 8}, S{8, 96, 80, 80}}) {
    Shape s{sh.n, sh.c, sh.h, sh.w};
    Arena& ar = run.arena();
    Tensor a = ar.tensor(s), b = ar.tensor(s), ya = ar.tensor(s), yb = ar.tensor(s);
    Tensor ga = ar.tensor(s), gb = ar.tensor(s), da = ar.tensor(s), db = ar.tensor(s);
    Tensor st = ar.tensor(Shape{s.n, 2, 1, 1});
    Tensor scratch = ar.tensor(Shape{1, int(ops::moments_norm_scratch_size(a)), 1, 1});
    fill(run.ctx(), a, 0.5f);
    fill(run.ctx(), b, -0.25f);
    fill(run.ctx(), ga, 1.0f);
    fill(run.ctx(), gb, 1.0f);
    nlohmann::json p = {{"batch", s.n}, {"c", s.c}, {"h", s.h}, {"w", s.w}};
    const double e = double(s.numel());
    {
      Recorder rec(run.ctx());
      ops::moments_norm_forward(rec, a, b, ya, yb, st, scratch);
      run.add("moments_norm", "forward", p, run.time(rec), 0, 4.0 * 6 * e);
    }
    {
      Recorder rec(run.ctx());
      ops::moments_norm_backward(rec, ga, gb, ya, yb, st, da, db, false, false, scratch);
      run.add("moments_norm", "backward", p, run.time(rec), 0, 4.0 * 10 * e);
    }
  }
}

}  // namespace occ::conf

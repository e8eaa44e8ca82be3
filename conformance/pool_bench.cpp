// Bench: 2x2 average pooling of a 4 x 3 x 320 x 320 image batch (the pyramid's first level),
// both passes (GB/s of input + output).
#include "conformance/bench.h"
#include "engine/ops/pool.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(pool) {
  Shape in{4, 3, 320, 320}, out = ops::avgpool2x2_shape(in);
  Tensor x = run.arena().tensor(in), y = run.arena().tensor(out);
  Tensor dx = run.arena().tensor(in), dy = run.arena().tensor(out);
  fill(run.ctx(), x, 1.0f);
  fill(run.ctx(), dy, 1.0f);
  nlohmann::json p = {{"batch", in.n}, {"c", in.c}, {"h", in.h}, {"w", in.w}};
  double bytes = 4.0 * double(in.numel() + out.numel());
  {
    Recorder rec(run.ctx());
    ops::avgpool2x2(rec, x, y);
    run.add("avgpool2x2", "forward", p, run.time(rec), -1, bytes);
  }
  {
    Recorder rec(run.ctx());
    ops::avgpool2x2_backward(rec, dy, dx, false);
    run.add("avgpool2x2", "backward", p, run.time(rec), -1, bytes);
  }
}

}  // namespace occ::conf

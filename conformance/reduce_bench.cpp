// Bench: sum and sum of squares over 16M elements (all passes; GB/s of the input read), and
// the sum's backward (a broadcast write of 16M elements).
#include "conformance/bench.h"
#include "engine/ops/reduce.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(reduce) {
  Shape s{1, 1, 1, 16 << 20};
  Tensor x = run.arena().tensor(s), out = run.arena().tensor(Shape{1, 1, 1, 1});
  Tensor scratch = run.arena().tensor(Shape{1, 1, 1, int(ops::reduce_scratch_size(x))});
  fill(run.ctx(), x, 0.5f);
  fill(run.ctx(), out, 1.0f);
  nlohmann::json p = {{"n", s.numel()}};
  double bytes = 4.0 * double(s.numel());
  {
    Recorder rec(run.ctx());
    ops::sum(rec, x, out, scratch);
    run.add("sum", "forward", p, run.time(rec), -1, bytes);
  }
  {
    Recorder rec(run.ctx());
    ops::sum_squares(rec, {x}, out, scratch);
    run.add("sum_squares", "forward", p, run.time(rec), -1, bytes);
  }
  {
    Recorder rec(run.ctx());
    ops::sum_backward(rec, out, x, false);
    run.add("sum", "backward", p, run.time(rec), -1, bytes);
  }
}

}  // namespace occ::conf

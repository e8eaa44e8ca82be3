// Bench: elementwise axpby / multiply at a decoder-like activation size (memory bound).
#include "conformance/bench.h"
#include "engine/ops/elementwise.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(elementwise) {
  Shape s{2, 64, 96, 96};
  Tensor a = run.arena().tensor(s), b = run.arena().tensor(s), y = run.arena().tensor(s);
  fill(run.ctx(), a, 1.0f);
  fill(run.ctx(), b, 2.0f);
  nlohmann::json p = {{"batch", s.n}, {"c", s.c}, {"h", s.h}, {"w", s.w}};
  {
    Recorder rec(run.ctx());
    ops::axpby(rec, a, 0.5f, b, 2.0f, y);
    run.add("axpby", "forward", p, run.time(rec), -1, 3.0 * 4 * s.numel());
  }
  {
    Recorder rec(run.ctx());
    ops::multiply(rec, a, b, y);
    run.add("multiply", "forward", p, run.time(rec), -1, 3.0 * 4 * s.numel());
  }
}

}  // namespace occ::conf

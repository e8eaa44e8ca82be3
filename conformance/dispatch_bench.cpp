// Bench: the fixed cost of a dispatch. 400 small axpby dispatches in one recording, of one
// workgroup (64 values) and of 16 (4,096 values), independent or each reading the one
// before (a barrier between every two). A run's time / 400 is what the driver adds to
// every dispatch of a graph (on lavapipe mostly the wake-up of its worker threads:
// LP_NUM_THREADS=0 runs them inline; docs/BENCH.md).
#include "conformance/bench.h"
#include "engine/ops/elementwise.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(dispatch) {
  constexpr int kDispatches = 400;
  for (int hw : {8, 64}) {
    const Shape s{1, 1, hw, hw};
    Tensor a = run.arena().tensor(s);
    fill(run.ctx(), a, 1.0f);
    std::vector<Tensor> ys;
    for (int i = 0; i < kDispatches; ++i) ys.push_back(run.arena().tensor(s));
    for (bool chained : {false, true}) {
      Recorder rec(run.ctx());
      for (int i = 0; i < kDispatches; ++i)
        ops::axpby(rec, chained && i ? ys[i - 1] : a, 0.5f, a, 2.0f, ys[i]);
      nlohmann::json p = {
          {"dispatches", kDispatches}, {"h", hw}, {"w", hw}, {"barriers", rec.barrier_count()}};
      run.add("dispatch", chained ? "chained" : "independent", p, run.time(rec));
    }
  }
  run.arena().reset();
}

}  // namespace occ::conf

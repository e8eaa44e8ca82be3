// Bench: the device's attainable multiply-add rate (pure arithmetic, no memory traffic in
// the loop), the ceiling of the conv kernels' GFLOP/s on the same device.
#include "conformance/bench.h"
#include "engine/ops/fma_peak.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(fma_peak) {
  const int count = 64 * 256;  // enough workgroups for every core
  Tensor y = run.arena().tensor(Shape{1, 1, 1, count});
  for (int chains : {4, 8, 16}) {  // the best of them is the device's attainable rate
    ops::FmaPeak p;
    p.chains = chains;
    p.iterations = (run.quick() ? 4 : 32) * 8 / chains;
    Recorder rec(run.ctx());
    ops::fma_peak(rec, y, p);
    nlohmann::json params = {{"invocations", count},
                             {"chains", chains},
                             {"steps", ops::FmaPeak::kUnroll * p.iterations}};
    run.add("fma_peak", "forward", params, run.time(rec), 2.0 * p.multiply_adds(count));
  }
}

}  // namespace occ::conf

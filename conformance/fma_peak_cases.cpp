// Conformance: the multiply-add peak kernel computes its recurrences (so its rate measures
// real work: a kernel that skipped steps would be off).
#include <fmt/format.h>

#include "conformance/harness.h"
#include "engine/ops/fma_peak.h"
#include "engine/runtime/recorder.h"
#include "reference/fma_peak_ref.h"

namespace occ::conf {

OCCFLOW_CONFORMANCE_SUITE(fma_peak) {
  using ops::FmaPeak;
  struct Case {
    int count, iterations, chains;
  };
  for (const Case c :
       {Case{1, 1, 8}, Case{7, 3, 1}, Case{129, 2, 16}, Case{1000, 1, 8}, Case{65, 2, 32}}) {
    FmaPeak p;
    p.iterations = c.iterations;
    p.chains = c.chains;
    // a near 1 and starts far from the fixed point b / (1 - a) = 1, so that after the
    // 256 steps of an iteration each step still shows (0.99^256 = 0.08).
    p.a = 0.99f;
    p.b = 0.01f;
    p.seed_step = 1e-2f;
    const auto want = ref::fma_peak(c.count, p.chains, int64_t(FmaPeak::kUnroll) * c.iterations,
                                    p.a, p.b, p.seed_step);
    Tensor y = run.output(Shape{1, 1, 1, c.count});
    Recorder rec(run.ctx());
    ops::fma_peak(rec, y, p);
    rec.run();
    // Each step rounds twice (or once, fused); the recurrence damps old errors by a = 0.99,
    // so each chain's error stays below 2 * 2^-24 / (1 - a) ~ 1.2e-5 of its value.
    run.record("fma_peak", "forward",
               fmt::format("{} x {} chains x {} iterations", c.count, c.chains, c.iterations),
               ref::rel_error(run.read(y), want), 3e-5);
  }
}

}  // namespace occ::conf

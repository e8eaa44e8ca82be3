// Bench: resize up2 (flow, 40x40 -> 80x80) and up4 (flow, 80x80 -> 320x320), batch 4, both
// passes (memory bound: GB/s of input + output).
#include "conformance/bench.h"
#include "engine/ops/resize.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(resize) {
  struct B {
    int factor, h;
  };
  for (B b : {B{2, 40}, B{4, 80}}) {
    Shape in{4, 2, b.h, b.h}, out{4, 2, b.h * b.factor, b.h * b.factor};
    Tensor x = run.arena().tensor(in), y = run.arena().tensor(out);
    Tensor dx = run.arena().tensor(in), dy = run.arena().tensor(out);
    fill(run.ctx(), x, 1.0f);
    fill(run.ctx(), dy, 1.0f);
    nlohmann::json p = {{"batch", in.n}, {"c", in.c},          {"h", in.h},
                        {"w", in.w},     {"factor", b.factor}, {"flow", true}};
    double bytes = 4.0 * double(in.numel() + out.numel());
    {
      Recorder rec(run.ctx());
      ops::upsample(rec, x, y, b.factor, true);
      run.add("resize", "forward", p, run.time(rec), -1, bytes);
    }
    {
      Recorder rec(run.ctx());
      ops::upsample_backward(rec, dy, dx, b.factor, false, true);
      run.add("resize", "backward", p, run.time(rec), -1, bytes);
    }
  }
}

}  // namespace occ::conf

// Bench: copy of a 2 x 64 x 96 x 96 activation into a channel slice of a wider tensor (a
// concat), and replicate padding 2 x 3 x 300 x 300 -> 320 x 320 (GB/s read + written).
#include "conformance/bench.h"
#include "engine/ops/copy.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(copy) {
  {
    Shape s{2, 64, 96, 96};
    Tensor x = run.arena().tensor(s);
    Tensor big = run.arena().tensor(Shape{2, 128, 96, 96});
    fill(run.ctx(), x, 1.0f);
    nlohmann::json p = {{"batch", s.n}, {"c", s.c}, {"h", s.h}, {"w", s.w}};
    Recorder rec(run.ctx());
    ops::copy(rec, x, big.channels(32, 64));
    run.add("copy", "forward", p, run.time(rec), -1, 8.0 * double(s.numel()));
  }
  {
    Shape in{2, 3, 300, 300}, out{2, 3, 320, 320};
    Tensor x = run.arena().tensor(in), y = run.arena().tensor(out);
    Tensor dx = run.arena().tensor(in);
    fill(run.ctx(), x, 1.0f);
    nlohmann::json p = {{"batch", in.n}, {"c", in.c},      {"h", in.h},
                        {"w", in.w},     {"out_h", out.h}, {"out_w", out.w}};
    double bytes = 4.0 * double(in.numel() + out.numel());
    {
      Recorder rec(run.ctx());
      ops::pad_replicate(rec, x, y);
      run.add("pad_replicate", "forward", p, run.time(rec), -1, bytes);
    }
    {
      Recorder rec(run.ctx());
      ops::pad_replicate_backward(rec, y, dx, false);
      run.add("pad_replicate", "backward", p, run.time(rec), -1, bytes);
    }
  }
}

}  // namespace occ::conf

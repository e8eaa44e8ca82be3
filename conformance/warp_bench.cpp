// Bench: the backward warp at a decoder feature shape (C = 64, 80 x 80) and the image warp
// at the crop size (C = 3, 320 x 320; the boundary dilated warp reads a raw window with an
// 8-pixel margin), batch 4 with both flow directions batched (N = 8). Bytes count each
// tensor once (x, flow, y; for the gradient by x the 8-byte accumulator per element, read
// and written by the scatter and read by the resolve pass).
#include "conformance/bench.h"
#include "engine/ops/warp.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(warp) {
  for (Shape s : {Shape{8, 64, 80, 80}, Shape{8, 3, 320, 320}}) {
    const Shape fs{s.n, 2, s.h, s.w};
    Arena& a = run.arena();
    Tensor x = a.tensor(s), flow = a.tensor(fs), y = a.tensor(s), dy = a.tensor(s);
    Tensor dx = a.tensor(s), dflow = a.tensor(fs);
    Tensor scratch = a.tensor({1, 1, 1, int(ops::warp_backward_scratch_elems(s))});
    fill(run.ctx(), x, 0.5f);
    fill(run.ctx(), flow, 1.25f);
    fill(run.ctx(), dy, 1.0f);
    nlohmann::json p = {{"batch", s.n}, {"c", s.c}, {"h", s.h}, {"w", s.w}};
    const double bx = 4.0 * s.numel(), bf = 4.0 * fs.numel();
    {
      Recorder rec(run.ctx());
      ops::warp_forward(rec, x, flow, y);
      run.add("warp", "forward", p, run.time(rec), -1, 2 * bx + bf);
    }
    {
      Recorder rec(run.ctx());
      ops::warp_backward(rec, dy, x, flow, Tensor(), dflow, false, false);
      run.add("warp", "grad_flow", p, run.time(rec), -1, 2 * bx + 2 * bf);
    }
    {
      Recorder rec(run.ctx());
      ops::warp_backward(rec, dy, x, flow, dx, dflow, false, false, scratch);
      run.add("warp", "grad_x+flow", p, run.time(rec), -1, 3 * bx + 2 * bf + 6 * bx);
    }
    if (s.c == 3) {
      const Shape rs{s.n, s.c, s.h + 16, s.w + 16};
      Tensor xr = a.tensor(rs), p0 = a.tensor({s.n, 2, 1, 1}), m = a.tensor({s.n, 1, s.h, s.w});
      fill(run.ctx(), xr, 0.5f);
      fill(run.ctx(), p0, 8.0f);
      {
        Recorder rec(run.ctx());
        ops::warp_window_forward(rec, xr, flow, p0, y, m);
        run.add("bdw_warp", "forward", p, run.time(rec), -1, 2 * bx + bf + bf / 2);
      }
      {
        Recorder rec(run.ctx());
        ops::warp_window_backward(rec, dy, xr, flow, p0, dflow, false);
        run.add("bdw_warp", "grad_flow", p, run.time(rec), -1, 2 * bx + 2 * bf);
      }
    }
  }
}

}  // namespace occ::conf

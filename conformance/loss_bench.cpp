// Bench: the fused loss kernels at the training shape (batch 4 -> 2N = 8, 320 x 320 crops,
// full resolution), forward (error + partials, finalize) and backward.
#include "conformance/bench.h"
#include "engine/runtime/transfer.h"
#include "loss/kernels.h"
#include "net/occlusion.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(loss) {
  Shape is = run.quick() ? Shape{2, 3, 128, 128} : Shape{8, 3, 320, 320};
  const int half = is.n / 2;
  Shape fs{is.n, 2, is.h, is.w}, ms{is.n, 1, is.h, is.w};
  Arena& ar = run.arena();
  Tensor a = ar.tensor(is), b = ar.tensor(is), ga = ar.tensor(is), gb = ar.tensor(is);
  Tensor flow = ar.tensor(fs), gflow = ar.tensor(fs), m = ar.tensor(ms), mo = ar.tensor(ms);
  Tensor occ = ar.tensor(ms), occ_in = ar.tensor(ms);
  Tensor valid = ar.tensor(ms), saved = ar.tensor(loss::kernels::census_saved_shape(is));
  Tensor loss = ar.tensor({1, 1, 1, 1}), norm = ar.tensor({1, 1, 1, loss::kernels::kNormFloats}),
         gl = ar.tensor({1, 1, 1, 1});
  Tensor pp = ar.tensor(loss::kernels::psi_loss_partials(is)),
         pc = ar.tensor(loss::kernels::census_partials(is));
  Tensor ps = ar.tensor(loss::kernels::smoothness_partials(fs));
  fill(run.ctx(), a, 0.4f);
  fill(run.ctx(), b, 0.45f);
  fill(run.ctx(), flow, 0.5f);
  fill(run.ctx(), m, 0.0f);  // everything visible and valid: every pixel is weighted
  fill(run.ctx(), mo, 0.0f);
  fill(run.ctx(), valid, 1.0f);
  fill(run.ctx(), gl, 1.0f);
  loss::kernels::LossWeights w{mo, valid, true};
  nlohmann::json p = {{"batch", is.n}, {"h", is.h}, {"w", is.w}};
  const double px = double(is.n) * is.hw();
  {
    Recorder rec(run.ctx());
    net::occlusion_masks(rec, flow, 0.05f, 0.5f, occ, occ_in);
    run.add("occlusion", "forward", p, run.time(rec), -1, px * 4 * (2 + 8 + 2));
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::psi_loss_forward(rec, a, b, w, half, pp, loss, norm);
    run.add("photometric", "forward", p, run.time(rec), -1, px * 4 * (6 + 2));
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::psi_loss_backward(rec, a, b, w, half, norm, gl, Tensor(), false, gb, false);
    run.add("photometric", "backward", p, run.time(rec), -1, px * 4 * (9 + 2));
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::census_forward(rec, a, b, w, half, pc, saved, loss, norm);
    run.add("census", "forward", p, run.time(rec), -1, px * 4 * (6 + 2 + 1));
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::census_backward(rec, a, b, saved, half, norm, gl, Tensor(), false, gb, false);
    run.add("census", "backward", p, run.time(rec), -1, px * 4 * (6 + 1 + 3));
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::smoothness_forward(rec, flow, half, ps, loss);
    run.add("smoothness", "forward", p, run.time(rec), -1, px * 4 * 2);
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::smoothness_backward(rec, flow, half, gl, gflow, false);
    run.add("smoothness", "backward", p, run.time(rec), -1, px * 4 * 4);
  }
  {
    Recorder rec(run.ctx());
    loss::kernels::mask_out(rec, a, m, ga);
    run.add("mask_out", "forward", p, run.time(rec), -1, px * 4 * 7);
  }
}

}  // namespace occ::conf

// Conformance: the smoothness loss L_s (mean |dx V| + mean |dy V| per direction, forward
// differences, means over N*2*H*(W-1) and N*2*(H-1)*W elements) forward + backward, with
// and without the edge weighting (not SPEC).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "conformance/harness.h"
#include "conformance/loss_case_util.h"
#include "engine/runtime/recorder.h"
#include "loss/kernels.h"
#include "net/occlusion.h"
#include "reference/loss_ref.h"

namespace occ::conf {
namespace {

using namespace loss_cases;

// quantized: integer flows, so many differences are exactly 0 (gradient sgn(0) = 0).
// edge > 0: the edge-weighted L_s (not SPEC) on a smooth image with noise, so the weights
// spread over (0, 1]; the image is a view like the flow when pad is set.
void smooth_case(SuiteRun& run, Shape s, int pad, bool acc, bool quantized, bool fd,
                 double edge = 0.0) {
  ref::Rng& rng = run.rng();
  const int half = s.n / 2;
  ref::RefTensor f = rng.tensor(s, -4.0, 4.0), g0 = rng.tensor(s);
  if (quantized)
    for (auto& v : f.d) v = std::round(v / 2);
  ref::RefTensor img = smooth_image(rng, Shape{s.n, 3, s.h, s.w}, 0.05);
  const ref::RefTensor* ip = edge > 0 ? &img : nullptr;
  const double gout = rng.uniform(0.5, 2.0);
  ref::RefTensor rg;
  double want = ref::smoothness_loss(f, half, gout, &rg, ip, edge);
  if (acc)
    for (size_t i = 0; i < rg.d.size(); ++i) rg.d[i] += g0.d[i];
  Tensor tf = run.input(f, pad), loss = run.output({1, 1, 1, 1});
  Tensor partials = run.output(loss::kernels::smoothness_partials(s));
  Tensor gl = run.input(ref::RefTensor({1, 1, 1, 1}, gout));
  Tensor tg = acc ? run.input(g0, pad) : run.output(s, pad);
  loss::kernels::SmoothEdge w;
  if (edge > 0) w = {run.input(img, pad), float(edge)};
  Recorder rec(run.ctx());
  loss::kernels::smoothness_forward(rec, tf, half, partials, loss, w);
  loss::kernels::smoothness_backward(rec, tf, half, gl, tg, acc, w);
  rec.run();
  std::string shape =
      fmt::format("{}{}{}{}", s.str(), quantized ? " ties" : "",
                  edge > 0 ? fmt::format(" edge {}", edge) : "", view_tag(pad, acc));
  run.record("smoothness", "forward", shape, scalar_error(run.read(loss)[0], want));
  run.record("smoothness", "backward", shape, ref::rel_error(run.read(tg), rg.d));
  if (fd) {
    ref::RefTensor pg;
    ref::smoothness_loss(f, half, gout, &pg, ip, edge);
    auto fn = [&](const std::vector<double>& x) {
      ref::RefTensor t = f;
      t.d = x;
      return gout * ref::smoothness_loss(t, half, 1.0, nullptr, ip, edge);
    };
    int samples = int(std::min<size_t>(f.d.size(), 80));
    run.record("smoothness", "ref vs fd", shape,
               ref::fd_error(pg.d, ref::finite_difference(fn, f.d, 1e-6, samples, rng.next())));
  }
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(loss_smoothness) {
  if (run.quick()) {
    smooth_case(run, {2, 2, 7, 5}, 2, true, false, true);
    smooth_case(run, {4, 2, 9, 6}, 0, false, true, true);
    smooth_case(run, {2, 2, 256, 256}, 1, false, false, false);  // 131072 elements / direction
    smooth_case(run, {2, 2, 7, 5}, 2, true, false, true, 10.0);
    return;
  }
  smooth_case(run, {2, 2, 1, 1}, 0, false, false, true);  // no difference at all: L = 0
  smooth_case(run, {2, 2, 1, 9}, 2, true, false, true);   // dx only
  smooth_case(run, {2, 2, 7, 1}, 0, false, false, true);  // dy only
  smooth_case(run, {2, 2, 7, 5}, 2, false, false, true);
  smooth_case(run, {2, 2, 7, 5}, 0, true, true, true);
  smooth_case(run, {4, 2, 33, 17}, 1, true, false, true);
  smooth_case(run, {4, 2, 33, 17}, 0, false, true, true);
  smooth_case(run, {4, 2, 256, 256}, 2, false, false, false);  // 262144 elements / direction
  smooth_case(run, {4, 2, 256, 256}, 0, true, true, false);
  // The edge weighting (lambdas.smooth_edge): weak, ARFlow's 10, and UFlow's 150.
  smooth_case(run, {2, 2, 1, 9}, 0, false, false, true, 10.0);
  smooth_case(run, {2, 2, 7, 1}, 2, false, false, true, 10.0);
  smooth_case(run, {2, 2, 7, 5}, 2, true, false, true, 1.0);
  smooth_case(run, {4, 2, 33, 17}, 0, false, true, true, 10.0);
  smooth_case(run, {4, 2, 33, 17}, 1, true, false, true, 150.0);
  smooth_case(run, {4, 2, 256, 256}, 2, false, false, false, 10.0);
}

}  // namespace occ::conf

// Conformance: the census loss L_c (7x7 census on grey 0..255, soft Hamming, psi, 3-pixel
// border) forward + gather backward against the direct per-pixel double reference (whose
// scatter-form gradient is checked by finite differences).
#include <fmt/format.h>

#include <algorithm>

#include "conformance/harness.h"
#include "conformance/loss_case_util.h"
#include "engine/runtime/recorder.h"
#include "loss/kernels.h"
#include "net/occlusion.h"
#include "reference/loss_ref.h"

namespace occ::conf {
namespace {

using namespace loss_cases;

struct CensusCase {
  Shape s;
  int weights;  // 0: w = 1, 1: w = a, 2: w = (1 - a) * b, 3: w = a * b
  bool smooth;  // smooth images (census in t's linear range) or uniform noise
  int pad;
  bool acc, grad_a, fd;
};

void census_case(SuiteRun& run, const CensusCase& cc) {
  Context& ctx = run.ctx();
  ref::Rng& rng = run.rng();
  const Shape s = cc.s;
  const int half = s.n / 2;
  ref::RefTensor a, b;
  if (cc.smooth) {
    a = smooth_image(rng, s, 0.002);
    b = a;  // the "warped" image: a plus small noise, some pixels exactly equal
    for (auto& v : b.d)
      if (rng.uniform(0, 1) < 0.8)
        v = double(float(std::clamp(v + rng.uniform(-0.01, 0.01), 0.0, 1.0)));
  } else {
    a = rng.tensor(s, 0.0, 1.0);
    b = rng.tensor(s, 0.0, 1.0);
  }
  ref::RefTensor ma = random_mask(rng, s, true), mb = random_mask(rng, s, cc.weights == 3);
  ref::WeightsRef wr{cc.weights >= 1 ? &ma : nullptr, cc.weights >= 2 ? &mb : nullptr,
                     cc.weights == 2};
  const double gout = rng.uniform(0.5, 2.0);
  ref::RefTensor ga0 = rng.tensor(s), gb0 = rng.tensor(s);
  ref::RefTensor rga, rgb;
  ref::TermSums sums;
  double want = ref::census_loss(a, b, wr, half, gout, &rga, &rgb, &sums);

  Tensor ta = run.input(a, cc.pad), tb = run.input(b, cc.pad);
  loss::kernels::LossWeights w;
  if (wr.a) w.a = run.input(ma, cc.pad);
  if (wr.b) w.b = run.input(mb, cc.pad);
  w.complement_a = wr.complement_a;
  Tensor partials = run.output(loss::kernels::census_partials(s));
  Tensor saved = run.output(loss::kernels::census_saved_shape(s), cc.pad);
  Tensor loss = run.output({1, 1, 1, 1}), norm = run.output({1, 1, 1, loss::kernels::kNormFloats});
  Tensor gl = run.input(ref::RefTensor({1, 1, 1, 1}, gout));
  Tensor tga = cc.grad_a ? (cc.acc ? run.input(ga0, cc.pad) : run.output(s, cc.pad)) : Tensor();
  Tensor tgb = cc.acc ? run.input(gb0, cc.pad) : run.output(s, cc.pad);
  Recorder rec(ctx);
  loss::kernels::census_forward(rec, ta, tb, w, half, partials, saved, loss, norm);
  loss::kernels::census_backward(rec, ta, tb, saved, half, norm, gl, tga, cc.acc, tgb, cc.acc);
  rec.run();

  static const char* wname[] = {"w=1", "w=a", "w=(1-a)*b", "w=a*b"};
  std::string shape = fmt::format("{} {} {}{}", s.str(), wname[cc.weights],
                                  cc.smooth ? "smooth" : "noise", view_tag(cc.pad, cc.acc));
  run.record("census", "forward", shape, scalar_error(run.read(loss)[0], want));
  record_term_sums(run, "census", shape, run.read(norm), sums);
  if (cc.acc)
    for (size_t i = 0; i < rga.d.size(); ++i) {
      rga.d[i] += ga0.d[i];
      rgb.d[i] += gb0.d[i];
    }
  run.record("census", "backward b", shape, ref::rel_error(run.read(tgb), rgb.d));
  if (cc.grad_a) run.record("census", "backward a", shape, ref::rel_error(run.read(tga), rga.d));
  // The saved coefficient w psi'(dist) (what the backward gathers).
  {
    std::vector<double> want_c;
    for (int n = 0; n < s.n; ++n)
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          bool in_border = x >= 3 && y >= 3 && x + 3 < s.w && y + 3 < s.h;
          double wt = in_border ? wr.at(n, y, x) : 0.0;
          want_c.push_back(wt * ref::psi_grad(ref::census_distance(a, b, n, y, x)));
        }
    run.record("census", "saved coeff", shape, ref::rel_error(run.read(saved), want_c));
  }
  if (cc.fd) {
    auto fa = [&](const std::vector<double>& x) {
      ref::RefTensor t = a;
      t.d = x;
      return gout * ref::census_loss(t, b, wr, half);
    };
    auto fb = [&](const std::vector<double>& x) {
      ref::RefTensor t = b;
      t.d = x;
      return gout * ref::census_loss(a, t, wr, half);
    };
    ref::RefTensor pa, pb;
    ref::census_loss(a, b, wr, half, gout, &pa, &pb);
    int samples = int(std::min<size_t>(a.d.size(), 40));
    double ea = ref::fd_error(pa.d, ref::finite_difference(fa, a.d, 1e-6, samples, rng.next()));
    double eb = ref::fd_error(pb.d, ref::finite_difference(fb, b.d, 1e-6, samples, rng.next()));
    run.record("census", "ref vs fd", shape, std::max(ea, eb));
  }
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(loss_census) {
  std::vector<CensusCase> cases;
  if (run.quick()) {
    cases = {{{2, 3, 7, 5}, 1, true, 0, false, true, true},
             {{4, 3, 12, 9}, 2, true, 2, true, true, true},
             {{2, 3, 256, 256}, 2, true, 1, false, false, false}};
  } else {
    cases = {{{2, 3, 1, 1}, 0, false, 0, false, true, true},
             {{2, 3, 7, 5}, 1, true, 2, true, true, true},
             {{2, 3, 9, 11}, 0, true, 0, false, true, true},
             {{2, 3, 9, 11}, 2, false, 1, true, false, true},
             {{4, 3, 13, 10}, 3, true, 2, false, true, true},
             {{4, 3, 33, 17}, 2, true, 0, true, true, true},
             {{4, 3, 33, 17}, 1, false, 2, false, true, false},
             // Past the loop limit: 131072 pixels per direction.
             {{4, 3, 256, 256}, 2, true, 1, false, true, false}};
  }
  for (const auto& c : cases) census_case(run, c);
}

}  // namespace occ::conf

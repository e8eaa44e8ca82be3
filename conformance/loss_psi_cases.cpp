// Conformance: the masked psi-mean loss (photometric L_p and the inpainting level term of
// L_a) forward + backward, every weighting option, and mask_out (Q = I (1 - M)).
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

// Weighting options: which masks are present and whether a is complemented.
struct WeightMode {
  bool a, b, complement;
  const char* name;
};
constexpr WeightMode kModes[] = {{false, false, false, "w=1"}, {true, false, false, "w=a"},
                                 {true, false, true, "w=1-a"}, {false, true, false, "w=b"},
                                 {true, true, false, "w=a*b"}, {true, true, true, "w=(1-a)*b"}};

void psi_case(SuiteRun& run, Shape s, const WeightMode& mode, int pad, bool acc, bool binary,
              bool ties, bool fd, bool grad_a_too) {
  Context& ctx = run.ctx();
  ref::Rng& rng = run.rng();
  const int half = s.n / 2;
  ref::RefTensor a = rng.tensor(s), b = rng.tensor(s);
  if (ties)  // exact zeros of a - b: the gradient there must be 0 (d|x|/dx = 0 at 0)
    for (size_t i = 0; i < a.d.size(); ++i)
      if (rng.uniform(0, 1) < 0.25) b.d[i] = a.d[i];
  ref::RefTensor ma = random_mask(rng, s, binary), mb = random_mask(rng, s, binary);
  ref::WeightsRef wr{mode.a ? &ma : nullptr, mode.b ? &mb : nullptr, mode.complement};
  const double gout = rng.uniform(0.5, 2.0);
  ref::RefTensor ga0 = rng.tensor(s), gb0 = rng.tensor(s);

  ref::RefTensor rga, rgb;
  ref::TermSums sums;
  double want = ref::psi_loss(a, b, wr, half, gout, &rga, &rgb, &sums);

  Tensor ta = run.input(a, pad), tb = run.input(b, pad);
  loss::kernels::LossWeights w;
  if (mode.a) w.a = run.input(ma, pad);
  if (mode.b) w.b = run.input(mb, pad);
  w.complement_a = mode.complement;
  Tensor partials = run.output(loss::kernels::psi_loss_partials(s));
  Tensor loss = run.output({1, 1, 1, 1}), norm = run.output({1, 1, 1, loss::kernels::kNormFloats});
  Tensor gl = run.input(ref::RefTensor({1, 1, 1, 1}, gout));
  Tensor tga = grad_a_too ? (acc ? run.input(ga0, pad) : run.output(s, pad)) : Tensor();
  Tensor tgb = acc ? run.input(gb0, pad) : run.output(s, pad);
  Recorder rec(ctx);
  loss::kernels::psi_loss_forward(rec, ta, tb, w, half, partials, loss, norm);
  loss::kernels::psi_loss_backward(rec, ta, tb, w, half, norm, gl, tga, acc, tgb, acc);
  rec.run();

  std::string shape = fmt::format("{} {}{}{}{}", s.str(), mode.name, binary ? " bin" : "",
                                  ties ? " ties" : "", view_tag(pad, acc));
  run.record("psi_loss", "forward", shape, scalar_error(run.read(loss)[0], want));
  record_term_sums(run, "psi_loss", shape, run.read(norm), sums);
  if (acc)
    for (size_t i = 0; i < rga.d.size(); ++i) {
      rga.d[i] += ga0.d[i];
      rgb.d[i] += gb0.d[i];
    }
  run.record("psi_loss", "backward b", shape, ref::rel_error(run.read(tgb), rgb.d));
  if (grad_a_too) run.record("psi_loss", "backward a", shape, ref::rel_error(run.read(tga), rga.d));

  if (fd) {  // the reference gradient against central finite differences (double)
    ref::RefTensor fa, fb;
    ref::psi_loss(a, b, wr, half, gout, &fa, &fb);
    auto fa_fn = [&](const std::vector<double>& x) {
      ref::RefTensor t = a;
      t.d = x;
      return gout * ref::psi_loss(t, b, wr, half);
    };
    auto fb_fn = [&](const std::vector<double>& x) {
      ref::RefTensor t = b;
      t.d = x;
      return gout * ref::psi_loss(a, t, wr, half);
    };
    int samples = int(std::min<size_t>(a.d.size(), 60));
    double ea = ref::fd_error(fa.d, ref::finite_difference(fa_fn, a.d, 1e-6, samples, rng.next()));
    double eb = ref::fd_error(fb.d, ref::finite_difference(fb_fn, b.d, 1e-6, samples, rng.next()));
    run.record("psi_loss", "ref vs fd", shape, std::max(ea, eb));
  }
}

void mask_out_case(SuiteRun& run, Shape s, int pad, bool acc) {
  ref::RefTensor x = run.rng().tensor(s), y0 = run.rng().tensor(s);
  ref::RefTensor m = random_mask(run.rng(), s, false);
  ref::RefTensor want = ref::mask_out(x, m);
  if (acc)
    for (size_t i = 0; i < want.d.size(); ++i) want.d[i] += y0.d[i];
  Tensor tx = run.input(x, pad), tm = run.input(m, pad);
  Tensor ty = acc ? run.input(y0, pad) : run.output(s, pad);
  Recorder rec(run.ctx());
  loss::kernels::mask_out(rec, tx, tm, ty, acc);
  rec.run();
  run.record("mask_out", "forward", s.str() + view_tag(pad, acc),
             ref::rel_error(run.read(ty), want.d), 1e-6);
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(loss_psi) {
  std::vector<Shape> small =
      run.quick() ? std::vector<Shape>{{2, 3, 1, 1}, {4, 3, 7, 5}}
                  : std::vector<Shape>{
                        {2, 3, 1, 1}, {2, 3, 7, 5}, {4, 3, 33, 17}, {4, 5, 9, 6}, {2, 1, 4, 3}};
  int k = 0;
  for (Shape s : small)
    for (const WeightMode& m : kModes) {
      int pad = (k % 2) ? 2 : 0;
      bool acc = (k / 2) % 2 == 1, binary = k % 3 != 0, ties = k % 4 == 1;
      psi_case(run, s, m, pad, acc, binary, ties, /*fd=*/true, /*grad_a_too=*/k % 3 != 1);
      ++k;
    }
  // One direction with no weight at all: its term is 0 / 1e-6 = 0, its gradient 0.
  {
    Shape s{2, 3, 7, 5};
    ref::Rng& rng = run.rng();
    ref::RefTensor a = rng.tensor(s), b = rng.tensor(s), ma = random_mask(rng, s, true);
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x) ma.at(1, 0, y, x) = 0.0;
    ref::WeightsRef wr{&ma, nullptr, false};
    ref::RefTensor rgb;
    double want = ref::psi_loss(a, b, wr, 1, 1.0, nullptr, &rgb);
    loss::kernels::LossWeights w{run.input(ma), Tensor(), false};
    Tensor ta = run.input(a), tb = run.input(b), loss = run.output({1, 1, 1, 1});
    Tensor norm = run.output({1, 1, 1, loss::kernels::kNormFloats}),
           partials = run.output(loss::kernels::psi_loss_partials(s));
    Tensor gl = run.input(ref::RefTensor({1, 1, 1, 1}, 1.0)), tgb = run.output(s);
    Recorder rec(run.ctx());
    loss::kernels::psi_loss_forward(rec, ta, tb, w, 1, partials, loss, norm);
    loss::kernels::psi_loss_backward(rec, ta, tb, w, 1, norm, gl, Tensor(), false, tgb, false);
    rec.run();
    run.record("psi_loss", "forward", s.str() + " empty dir",
               scalar_error(run.read(loss)[0], want));
    run.record("psi_loss", "backward b", s.str() + " empty dir",
               ref::rel_error(run.read(tgb), rgb.d));
  }
  // Past the loop limit: N*H*W = 131072 (quick: 65536) pixels per direction.
  Shape big = run.quick() ? Shape{2, 3, 256, 256} : Shape{4, 3, 256, 256};
  psi_case(run, big, kModes[5], 2, false, true, false, false, true);
  if (!run.quick()) psi_case(run, big, kModes[0], 0, true, false, true, false, false);

  for (Shape s : {Shape{2, 3, 1, 1}, Shape{4, 3, 33, 17}})
    for (int pad : {0, 1}) mask_out_case(run, s, pad, pad == 1);
}

}  // namespace occ::conf

// Conformance: the cost volume (correlation) forward and backward to both feature maps, with
// and without the fused LReLU, radius 1 and 4, odd sizes, C not a multiple of 4, batch > 1,
// channel-slice views for every input and output, NaN-poisoned outputs, accumulate.
//
// Loop limit: the forward loops over C per invocation (C * (2r+1) * 4 unrolled FMAs) and the
// backward over (2r+1) * 4 channels per invocation, so no invocation comes near 65,535
// iterations for any channel count the network uses (C <= 196); the 196-channel case below
// is the network's largest.
#include <fmt/format.h>

#include <cmath>
#include <limits>

#include "conformance/harness.h"
#include "engine/ops/correlation.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "reference/correlation_ref.h"

namespace occ::conf {
namespace {

// An output slice of a bigger tensor whose other channels hold a sentinel; intact() checks
// that nothing outside the slice was written.
struct SlicedOut {
  Tensor big, t;
  int pad = 0;
  static constexpr float kSentinel = 12345.0f;
  SlicedOut(SuiteRun& run, Shape s, int pad_c) : pad(pad_c) {
    if (pad_c == 0) {
      t = run.output(s);
      return;
    }
    big = run.arena().tensor(Shape{s.n, s.c + 2 * pad_c, s.h, s.w});
    fill(run.ctx(), big, kSentinel);
    t = big.channels(pad_c, s.c);
    fill(run.ctx(), t, std::numeric_limits<float>::quiet_NaN());
  }
  bool intact(SuiteRun& run) const {
    if (pad == 0) return true;
    const Shape& s = big.shape();
    std::vector<float> v = run.read(big);
    for (int n = 0; n < s.n; ++n)
      for (int c = 0; c < s.c; ++c) {
        if (c >= pad && c < s.c - pad) continue;
        for (int64_t i = 0; i < s.hw(); ++i)
          if (v[(size_t(n) * s.c + c) * s.hw() + i] != kSentinel) return false;
      }
    return true;
  }
};

struct Case {
  Shape s;
  int radius;
  bool lrelu;
  int pad_in, pad_out;
  bool acc;
  int grads;  // 3: both, 1: only dfa, 2: only dfb
};

std::vector<Case> cases(bool quick) {
  if (quick)
    return {{{1, 1, 1, 1}, 1, true, 0, 0, false, 3},
            {{2, 3, 7, 5}, 4, true, 2, 3, true, 3},
            {{1, 5, 9, 11}, 1, false, 1, 0, false, 1},
            {{2, 6, 5, 6}, 4, false, 0, 1, true, 2}};
  return {{{1, 1, 1, 1}, 1, true, 0, 0, false, 3},   {{1, 1, 1, 1}, 4, false, 1, 1, true, 3},
          {{1, 3, 7, 5}, 1, true, 0, 0, false, 3},   {{1, 3, 7, 5}, 4, true, 2, 3, true, 3},
          {{2, 5, 33, 17}, 4, true, 0, 2, false, 3}, {{2, 5, 33, 17}, 1, false, 1, 0, true, 3},
          {{3, 7, 9, 11}, 4, false, 0, 0, true, 1},  {{2, 6, 5, 6}, 4, true, 2, 0, false, 2},
          {{2, 196, 5, 5}, 4, true, 0, 3, true, 3},  {{1, 64, 20, 18}, 4, true, 1, 1, false, 3},
          {{2, 2, 3, 14}, 4, true, 0, 0, false, 3},  {{3, 20, 2, 3}, 4, true, 1, 2, true, 3}};
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(correlation) {
  Context& ctx = run.ctx();
  auto& rng = run.rng();

  // 1) The reference backward against central finite differences of sum(y * g).
  for (auto [s, r, lrelu] :
       {std::tuple{Shape{1, 3, 7, 5}, 1, true}, std::tuple{Shape{2, 5, 6, 4}, 4, true},
        std::tuple{Shape{1, 4, 5, 7}, 2, false}}) {
    ref::RefTensor fa = rng.tensor(s), fb = rng.tensor(s);
    ref::RefTensor y = ref::correlation_forward(fa, fb, r, lrelu);
    ref::RefTensor g = rng.tensor(y.s);
    ref::RefTensor dfa, dfb;
    ref::correlation_backward(g, y, fa, fb, r, lrelu, &dfa, &dfb);
    auto fa_fn = [&](const std::vector<double>& v) {
      ref::RefTensor t = fa;
      t.d = v;
      return ref::dot(ref::correlation_forward(t, fb, r, lrelu).d, g.d);
    };
    auto fb_fn = [&](const std::vector<double>& v) {
      ref::RefTensor t = fb;
      t.d = v;
      return ref::dot(ref::correlation_forward(fa, t, r, lrelu).d, g.d);
    };
    const int samples = run.quick() ? 24 : 0;
    std::string shape = fmt::format("{} r={}{}", s.str(), r, lrelu ? " lrelu" : "");
    run.record("correlation", "ref fd grad_a", shape,
               ref::fd_error(dfa.d, ref::finite_difference(fa_fn, fa.d, 1e-6, samples, rng.next())),
               1e-6);
    run.record("correlation", "ref fd grad_b", shape,
               ref::fd_error(dfb.d, ref::finite_difference(fb_fn, fb.d, 1e-6, samples, rng.next())),
               1e-6);
  }

  // 2) The shaders against the reference.
  for (const Case& k : cases(run.quick())) {
    const Shape s = k.s;
    const int d = 2 * k.radius + 1;
    const Shape vs{s.n, d * d, s.h, s.w};
    ref::RefTensor fa = rng.tensor(s), fb = rng.tensor(s);
    std::string shape =
        fmt::format("{} r={}{}{}{}{}", s.str(), k.radius, k.lrelu ? " lrelu" : "",
                    k.pad_in ? " view-in" : "", k.pad_out ? " view-out" : "", k.acc ? " acc" : "");
    Tensor ta = run.input(fa, k.pad_in), tb = run.input(fb, k.pad_in);
    SlicedOut ty(run, vs, k.pad_out);
    {
      Recorder rec(ctx);
      ops::correlation_forward(rec, ta, tb, ty.t, k.radius, k.lrelu);
      rec.run();
    }
    ref::RefTensor y = ref::correlation_forward(fa, fb, k.radius, k.lrelu);
    run.record("correlation", "forward", shape, ref::rel_error(run.read(ty.t), y.d));
    run.record("correlation", "forward slice", shape, ty.intact(run) ? 0.0 : 1.0, 0.0,
               "channels outside the output view untouched");

    // Backward: the same float y feeds the reference and the shader (LReLU' by its sign).
    ref::RefTensor yf = ref::RefTensor::from_float(vs, y.to_float());
    ref::RefTensor g = rng.tensor(vs);
    Tensor tg = run.input(g, k.pad_in), tyin = run.input(yf, k.pad_out);
    ref::RefTensor base_a = rng.tensor(s), base_b = rng.tensor(s);
    const bool want_a = k.grads & 1, want_b = k.grads & 2;
    SlicedOut da(run, s, k.pad_out), db(run, s, k.pad_out);
    if (k.acc) {
      upload(ctx, da.t, base_a.to_float());
      upload(ctx, db.t, base_b.to_float());
    }
    {
      Recorder rec(ctx);
      ops::correlation_backward(rec, tg, k.lrelu ? tyin : Tensor(), ta, tb,
                                want_a ? da.t : Tensor(), want_b ? db.t : Tensor(), k.radius,
                                k.lrelu, k.acc);
      rec.run();
    }
    ref::RefTensor ra, rb;
    ref::correlation_backward(g, yf, fa, fb, k.radius, k.lrelu, &ra, &rb);
    if (k.acc)
      for (size_t i = 0; i < ra.d.size(); ++i) {
        ra.d[i] += base_a.d[i];
        rb.d[i] += base_b.d[i];
      }
    if (want_a) run.record("correlation", "grad_a", shape, ref::rel_error(run.read(da.t), ra.d));
    if (want_b) run.record("correlation", "grad_b", shape, ref::rel_error(run.read(db.t), rb.d));
    // A skipped gradient is left alone (still poisoned / still the accumulate base).
    if (!want_a || !want_b) {
      const SlicedOut& skipped = want_a ? db : da;
      std::vector<float> v = run.read(skipped.t);
      const ref::RefTensor& base = want_a ? base_b : base_a;
      bool untouched = true;
      for (size_t i = 0; i < v.size(); ++i)
        untouched = untouched && (k.acc ? v[i] == float(base.d[i]) : std::isnan(v[i]));
      run.record("correlation", "skipped grad", shape, untouched ? 0.0 : 1.0, 0.0);
    }
    run.record("correlation", "backward slice", shape, da.intact(run) && db.intact(run) ? 0.0 : 1.0,
               0.0, "channels outside the gradient views untouched");
  }
}

}  // namespace occ::conf

// Conformance: the joint moments normalisation (SPEC §2.2 step 3) forward and backward
// against the double reference; the reference backward against finite differences through
// mu and var. Odd shapes, 1 x 1 maps, constant maps (var = 0: rstd = 1 / sqrt(eps)), a large
// mean next to a small spread (cancellation), channel-slice views in and out, NaN-poisoned
// outputs, accumulate, one gradient skipped, and a sample of 1.4M values (a one-invocation
// loop over it would pass lavapipe's 65,535-iteration limit; the merge tree loops 16 at most).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "conformance/harness.h"
#include "engine/ops/moments_norm.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "reference/moments_norm_ref.h"

namespace occ::conf {
namespace {

struct Case {
  Shape s;
  int pad_in, pad_out;
  bool acc;
  int grads;      // 3: both, 1: only da, 2: only db
  double lo, hi;  // input range
  bool constant;  // every value of a and b the same
};

std::vector<Case> cases(bool quick) {
  std::vector<Case> c = {
      {{2, 3, 1, 1}, 0, 0, false, 3, -1, 1, false}, {{2, 3, 7, 5}, 2, 3, true, 3, -1, 1, false},
      {{2, 5, 9, 11}, 1, 0, false, 1, 0, 2, false}, {{3, 2, 5, 6}, 0, 1, true, 2, -3, 1, false},
      {{2, 4, 3, 3}, 1, 1, false, 3, 0, 0, true},
  };
  if (quick) return c;
  c.push_back({{1, 1, 1, 1}, 1, 2, true, 3, 0, 0, true});
  c.push_back({{4, 7, 13, 17}, 0, 0, false, 3, -1, 1, false});
  c.push_back({{2, 6, 33, 31}, 2, 0, true, 3, 99, 101, false});   // mean 100, spread 0.58
  c.push_back({{8, 48, 8, 8}, 0, 2, false, 3, -0.2, 1, false});   // a decoder level's shape
  c.push_back({{2, 8, 300, 300}, 0, 0, false, 3, -1, 1, false});  // 1.44M values a sample
  return c;
}

double max_abs_diff(const std::vector<float>& got, const std::vector<double>& want) {
  double e = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    if (!std::isfinite(got[i])) return INFINITY;
    e = std::max(e, std::abs(double(got[i]) - want[i]));
  }
  return e;
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(moments_norm) {
  Context& ctx = run.ctx();
  auto& rng = run.rng();

  // 1) The reference backward (chain rule through mu and var) against central finite
  //    differences of sum(ya * ga + yb * gb).
  // 1 x 1 maps of one channel are left out here: two values normalise to +-1 whatever they
  // are, so the gradient is O(eps) and a relative comparison has nothing to measure (the
  // constant 1 x 1 x 1 x 1 case below covers the shape).
  for (Shape s : {Shape{1, 3, 1, 1}, Shape{2, 3, 4, 5}, Shape{1, 2, 7, 3}}) {
    ref::RefTensor a = rng.tensor(s), b = rng.tensor(s, -0.5, 2.0);
    ref::RefTensor ga = rng.tensor(s), gb = rng.tensor(s);
    ref::RefTensor da, db;
    ref::moments_norm_backward(a, b, ga, gb, &da, &db);
    auto loss = [&](const ref::RefTensor& ta, const ref::RefTensor& tb) {
      ref::MomentsNormOut o = ref::moments_norm_forward(ta, tb);
      return ref::dot(o.ya.d, ga.d) + ref::dot(o.yb.d, gb.d);
    };
    auto fa = [&](const std::vector<double>& v) {
      ref::RefTensor t = a;
      t.d = v;
      return loss(t, b);
    };
    auto fb = [&](const std::vector<double>& v) {
      ref::RefTensor t = b;
      t.d = v;
      return loss(a, t);
    };
    run.record("moments_norm", "ref fd grad_a", s.str(),
               ref::fd_error(da.d, ref::finite_difference(fa, a.d, 1e-6)), 1e-6);
    run.record("moments_norm", "ref fd grad_b", s.str(),
               ref::fd_error(db.d, ref::finite_difference(fb, b.d, 1e-6)), 1e-6);
  }

  // 2) The shaders against the reference.
  for (const Case& k : cases(run.quick())) {
    const Shape s = k.s;
    ref::RefTensor a, b;
    if (k.constant) {
      a = ref::RefTensor(s, double(0.3f));
      b = ref::RefTensor(s, double(0.3f));
    } else {
      a = rng.tensor(s, k.lo, k.hi);
      b = rng.tensor(s, k.lo, k.hi);
    }
    const std::string shape = fmt::format(
        "{}{}{}{}{}{}", s.str(), k.pad_in ? " view-in" : "", k.pad_out ? " view-out" : "",
        k.acc ? " acc" : "", k.constant ? " constant" : "", k.lo > 10 ? " mean 100" : "");
    Tensor ta = run.input(a, k.pad_in), tb = run.input(b, k.pad_in);
    Tensor ya = run.output(s, k.pad_out), yb = run.output(s, k.pad_out);
    Tensor stats = run.output(Shape{s.n, 2, 1, 1});
    Tensor scratch = run.output(Shape{1, int(ops::moments_norm_scratch_size(ta)), 1, 1});
    {
      Recorder rec(ctx);
      ops::moments_norm_forward(rec, ta, tb, ya, yb, stats, scratch);
      rec.run();
    }
    ref::MomentsNormOut want = ref::moments_norm_forward(a, b);
    std::vector<double> want_stats;
    for (int n = 0; n < s.n; ++n) {
      want_stats.push_back(want.mu[n]);
      want_stats.push_back(want.rstd[n]);
    }
    if (k.constant) {
      // y is exactly 0 in the reference; the shader's mu may differ from x by rounding,
      // amplified by rstd = 1000: an absolute bound.
      run.record("moments_norm", "forward a", shape, max_abs_diff(run.read(ya), want.ya.d), 1e-3,
                 "absolute: var = 0");
      run.record("moments_norm", "forward b", shape, max_abs_diff(run.read(yb), want.yb.d), 1e-3,
                 "absolute: var = 0");
    } else {
      run.record("moments_norm", "forward a", shape, ref::rel_error(run.read(ya), want.ya.d));
      run.record("moments_norm", "forward b", shape, ref::rel_error(run.read(yb), want.yb.d));
    }
    run.record("moments_norm", "stats", shape, ref::rel_error(run.read(stats), want_stats));

    // Backward from the shader's own forward outputs (as in the graph).
    ref::RefTensor ga = rng.tensor(s), gb = rng.tensor(s);
    Tensor tga = run.input(ga, k.pad_in), tgb = run.input(gb, k.pad_in);
    ref::RefTensor base_a = rng.tensor(s), base_b = rng.tensor(s);
    const bool want_a = k.grads & 1, want_b = k.grads & 2;
    Tensor da = run.output(s, k.pad_out), db = run.output(s, k.pad_out);
    if (k.acc) {
      upload(ctx, da, base_a.to_float());
      upload(ctx, db, base_b.to_float());
    }
    {
      Recorder rec(ctx);
      ops::moments_norm_backward(rec, tga, tgb, ya, yb, stats, want_a ? da : Tensor(),
                                 want_b ? db : Tensor(), k.acc, k.acc, scratch);
      rec.run();
    }
    ref::RefTensor ra, rb;
    ref::moments_norm_backward(a, b, ga, gb, &ra, &rb);
    if (k.acc)
      for (size_t i = 0; i < ra.d.size(); ++i) {
        ra.d[i] += base_a.d[i];
        rb.d[i] += base_b.d[i];
      }
    // The mean-100 case: y carries float rounding of x - mu (x ~ 100, ulp 7.6e-6, over a
    // spread of 0.58), and the gradient inherits it.
    const double tol = k.lo > 10 ? 1e-3 : kDefaultTol;
    if (want_a)
      run.record("moments_norm", "grad_a", shape, ref::rel_error(run.read(da), ra.d), tol);
    if (want_b)
      run.record("moments_norm", "grad_b", shape, ref::rel_error(run.read(db), rb.d), tol);
    if (!want_a || !want_b) {
      std::vector<float> v = run.read(want_a ? db : da);
      const ref::RefTensor& base = want_a ? base_b : base_a;
      bool untouched = true;
      for (size_t i = 0; i < v.size(); ++i)
        untouched = untouched && (k.acc ? v[i] == float(base.d[i]) : std::isnan(v[i]));
      run.record("moments_norm", "skipped grad", shape, untouched ? 0.0 : 1.0, 0.0);
    }
  }

  // 3) Determinism: the same inputs twice give bit-identical outputs.
  {
    const Shape s{2, 6, 33, 31};
    ref::RefTensor a = rng.tensor(s), b = rng.tensor(s);
    Tensor ta = run.input(a), tb = run.input(b);
    std::vector<float> first;
    bool same = true;
    for (int rep = 0; rep < 2; ++rep) {
      Tensor ya = run.output(s), yb = run.output(s), st = run.output(Shape{s.n, 2, 1, 1});
      Tensor scratch = run.output(Shape{1, int(ops::moments_norm_scratch_size(ta)), 1, 1});
      Recorder rec(ctx);
      ops::moments_norm_forward(rec, ta, tb, ya, yb, st, scratch);
      rec.run();
      std::vector<float> v = run.read(ya);
      if (rep == 0)
        first = v;
      else
        same = std::equal(v.begin(), v.end(), first.begin(),
                          [](float x, float y) { return std::memcmp(&x, &y, sizeof x) == 0; });
    }
    run.record("moments_norm", "bit-identical rerun", s.str(), same ? 0.0 : 1.0, 0.0);
  }
}

}  // namespace occ::conf

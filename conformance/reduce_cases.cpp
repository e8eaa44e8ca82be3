// Conformance: sum / mean / weighted sum / per-sample sum / sum of squares / all-finite
// reductions (two-pass-and-more tree, deterministic) and the backward of sum, mean and
// weighted sum.
//
// Tolerance of a forward reduction (argued, tighter than the default): every pass sums 16
// values as a pairwise tree, so each input reaches the result through at most
// L = 4 * (passes) float additions, passes <= ceil(log16(n)) + 2 (first pass, the middle
// passes, the final one; zero padding adds no error). To first order the error is then at
// most L * 2^-24 * sum|t_i| over the summed terms t_i (one more rounding for a product
// x * w or x * x, two more for mean's scale 1 / n), whatever their signs. The suite records
// |gpu - ref| / sum|t_i| against (L + 3) * 2^-24: about 2e-6 for 16M elements, where a
// sequential float sum could be off by ~n * 2^-24 (worst case) or sqrt(n) * 2^-24 ~ 2.4e-4
// typically.
#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "conformance/harness.h"
#include "engine/ops/reduce.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "reference/reduce_ref.h"

namespace occ::conf {
namespace {

double tree_tol(int64_t n) {
  int passes = int(std::ceil(std::log(double(std::max<int64_t>(n, 2))) / std::log(16.0))) + 2;
  return (4 * passes + 3) * std::ldexp(1.0, -24);
}

// |got - want| / scale (scale = the sum of the terms' magnitudes); Inf if got is not finite.
double scaled_error(double got, double want, double scale) {
  if (!std::isfinite(got)) return std::numeric_limits<double>::infinity();
  return std::abs(got - want) / (scale + 1e-300);
}

double abs_sum(const ref::RefTensor& x) {
  double s = 0;
  for (double v : x.d) s += std::abs(v);
  return s;
}
ref::RefTensor abs_of(const ref::RefTensor& x) {
  ref::RefTensor a = x;
  for (double& v : a.d) v = std::abs(v);
  return a;
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(reduce) {
  Context& ctx = run.ctx();
  auto scratch_for = [&](int64_t n) { return run.output(Shape{1, 1, 1, int(n)}); };

  // --- swept shapes, views, weights (same shape and a broadcast 1-channel mask) ---
  std::vector<Shape> shapes = {
      {1, 1, 1, 1}, {1, 3, 7, 5}, {2, 5, 33, 17}, {3, 2, 64, 64}, {2, 81, 20, 24}};
  if (run.quick()) shapes = {{1, 1, 1, 1}, {2, 3, 7, 5}, {2, 5, 33, 17}};
  int k = 0;
  for (Shape s : shapes) {
    for (int pad : {0, 2}) {
      bool acc = (k++ % 2) == 1;
      std::string shape = fmt::format("{}{}", s.str(), pad ? " view" : "");
      ref::RefTensor x = run.rng().tensor(s), x2 = run.rng().tensor({s.n, 3, 5, 7});
      ref::RefTensor w = run.rng().tensor(s, 0, 1), m = run.rng().tensor({s.n, 1, s.h, s.w}, 0, 1);
      Tensor tx = run.input(x, pad), tx2 = run.input(x2, 1), tw = run.input(w, pad),
             tm = run.input(m, pad);
      Tensor outs = run.output(Shape{6, 1, 1, 1});
      Tensor per = run.output(Shape{s.n, 1, 1, 1});
      Tensor scratch = scratch_for(ops::reduce_scratch_size(std::vector<Tensor>{tx, tx2, tx}));
      Recorder rec(ctx);
      ops::sum(rec, tx, outs.batch(0, 1), scratch);
      ops::mean(rec, tx, outs.batch(1, 1), scratch);
      ops::weighted_sum(rec, tx, tw, outs.batch(2, 1), scratch);
      ops::weighted_sum(rec, tx, tm, outs.batch(3, 1), scratch);
      ops::sum_squares(rec, {tx, tx2}, outs.batch(4, 1), scratch);
      ops::all_finite(rec, {tx, tx2}, outs.batch(5, 1), scratch);
      // The losses' normalised form, with a same-shape weight and with a broadcast mask.
      Tensor wm = run.output(Shape{2, 1, 1, 1}), wsums = run.output(Shape{2, 1, 1, 1});
      ops::weighted_mean(rec, tx, tw, wm.batch(0, 1), wsums.batch(0, 1), scratch);
      ops::weighted_mean(rec, tx, tm, wm.batch(1, 1), wsums.batch(1, 1), scratch);
      ops::sum_per_sample(rec, tx, per, scratch);
      rec.run();
      std::vector<float> got = run.read(outs), got_per = run.read(per);
      int64_t n = s.numel();
      double tol = tree_tol(n), sa = abs_sum(x);
      ref::RefTensor ax = abs_of(x);
      run.record("sum", "forward", shape, scaled_error(got[0], ref::sum(x), sa), tol);
      run.record("mean", "forward", shape, scaled_error(got[1], ref::mean(x), sa / n), tol);
      run.record("weighted_sum", "forward", shape + " w",
                 scaled_error(got[2], ref::weighted_sum(x, w), ref::weighted_sum(ax, w)), tol);
      run.record("weighted_sum", "forward", shape + " mask",
                 scaled_error(got[3], ref::weighted_sum(x, m), ref::weighted_sum(ax, m)), tol);
      run.record("sum_squares", "forward", shape + " +3x5x7",
                 scaled_error(got[4], ref::sum_squares({x, x2}), ref::sum_squares({x, x2})),
                 tree_tol(n + x2.s.numel()));
      run.record("all_finite", "forward", shape, got[5] == 1.0f ? 0.0 : 1.0, 0.0);
      {
        // num / (den + eps): the numerator's and the (non-negative) denominator's tree
        // errors add, plus the eps addition and the division.
        std::vector<float> gm = run.read(wm), gs = run.read(wsums);
        const ref::RefTensor* ws[2] = {&w, &m};
        for (int i = 0; i < 2; ++i) {
          const ref::RefTensor& wt = *ws[i];
          double den = ref::sum(wt) + 1e-6;
          double tol_m = tree_tol(n) + tree_tol(wt.s.numel());
          std::string tag = shape + (i ? " mask" : " w");
          run.record(
              "weighted_mean", "forward", tag,
              scaled_error(gm[i], ref::weighted_mean(x, wt, 1e-6), ref::weighted_sum(ax, wt) / den),
              tol_m);
          run.record("weighted_mean", "forward", tag + " wsum",
                     scaled_error(gs[i], ref::sum(wt), ref::sum(wt)), tree_tol(wt.s.numel()));
        }
      }
      std::vector<double> want_per = ref::sum_per_sample(x), abs_per = ref::sum_per_sample(ax);
      double e = 0;
      for (int i = 0; i < s.n; ++i)
        e = std::max(e, scaled_error(got_per[i], want_per[i], abs_per[i]));
      run.record("sum_per_sample", "forward", shape, e, tree_tol(n / s.n));

      // Backward: dx (+)= g (* w), checked against the reference, whose own gradient is
      // checked by central differences of g * f(x).
      double g = run.rng().uniform(-2, 2);
      g = float(g);
      ref::RefTensor gt(Shape{1, 1, 1, 1}, g), d0 = run.rng().tensor(s);
      Tensor tg = run.input(gt);
      std::string bshape = shape + (acc ? " acc" : "");
      struct B {
        const char* op;
        ref::RefTensor want;
        std::function<double(const ref::RefTensor&)> f;
        const Tensor* w;
      };
      std::vector<B> bs = {
          {"sum", ref::sum_backward(g, s), [&](const ref::RefTensor& t) { return g * ref::sum(t); },
           nullptr},
          {"mean", ref::mean_backward(g, s),
           [&](const ref::RefTensor& t) { return g * ref::mean(t); }, nullptr},
          {"weighted_sum", ref::weighted_sum_backward(g, w, s),
           [&](const ref::RefTensor& t) { return g * ref::weighted_sum(t, w); }, &tw},
          {"weighted_sum", ref::weighted_sum_backward(g, m, s),
           [&](const ref::RefTensor& t) { return g * ref::weighted_sum(t, m); }, &tm},
          {"weighted_mean", ref::weighted_mean_backward(g, w, s, 1e-6),
           [&](const ref::RefTensor& t) { return g * ref::weighted_mean(t, w, 1e-6); }, &tw},
          {"weighted_mean", ref::weighted_mean_backward(g, m, s, 1e-6),
           [&](const ref::RefTensor& t) { return g * ref::weighted_mean(t, m, 1e-6); }, &tm},
      };
      for (size_t b = 0; b < bs.size(); ++b) {
        auto fd = ref::finite_difference(
            [&](const std::vector<double>& v) {
              ref::RefTensor t(s);
              t.d = v;
              return bs[b].f(t);
            },
            x.d, 1e-6, 50);
        std::string tag = bshape + (b >= 2 ? (b % 2 ? " mask" : " w") : "");
        run.record(bs[b].op, "ref fd", tag, ref::fd_error(bs[b].want.d, fd), 1e-6);
        Tensor tdx = acc ? run.input(d0, pad) : run.output(s, pad);
        Recorder rb(ctx);
        if (b == 0) ops::sum_backward(rb, tg, tdx, acc);
        if (b == 1) ops::mean_backward(rb, tg, tdx, acc);
        if (b == 2 || b == 3) ops::weighted_sum_backward(rb, tg, *bs[b].w, tdx, acc);
        // weighted_mean's backward takes the sum(w) its forward left (wsums, from above).
        if (b >= 4) ops::weighted_mean_backward(rb, tg, *bs[b].w, wsums.batch(b - 4, 1), tdx, acc);
        rb.run();
        ref::RefTensor want = bs[b].want;
        if (acc)
          for (size_t i = 0; i < want.d.size(); ++i) want.d[i] += d0.d[i];
        // One or two float roundings (g * w, the accumulate add, 1 / n); weighted_mean's
        // also carry the error of the reduced sum(w) and a division.
        double tol_b = b >= 4 ? tree_tol(bs[b].w == &tm ? m.s.numel() : n) + 1e-7 : 1e-6;
        run.record(bs[b].op, "backward", tag, ref::rel_error(run.read(tdx), want.d), tol_b);
      }
    }
  }

  // --- past the loop limit: one invocation summing these naively would loop millions of
  // times (lavapipe silently stops at 65,535); the tree keeps it at 16 per invocation ---
  {
    Shape big = run.quick() ? Shape{1, 1, 1, 2 << 20} : Shape{1, 1, 1, 16 << 20};
    ref::RefTensor x = run.rng().tensor(big, 0, 1);
    Tensor tx = run.input(x);
    Tensor scratch = scratch_for(ops::reduce_scratch_size(tx));
    Tensor outs = run.output(Shape{4, 1, 1, 1});
    Recorder rec(ctx);
    ops::sum(rec, tx, outs.batch(0, 1), scratch);
    ops::mean(rec, tx, outs.batch(1, 1), scratch);
    ops::sum_squares(rec, {tx}, outs.batch(2, 1), scratch);
    ops::all_finite(rec, {tx}, outs.batch(3, 1), scratch);
    rec.run();
    std::vector<float> got = run.read(outs);
    rec.run();  // replay: bit-identical
    std::vector<float> again = run.read(outs);
    Recorder rec2(ctx);  // a fresh recording: bit-identical too
    ops::sum(rec2, tx, outs.batch(0, 1), scratch);
    rec2.run();
    float third = run.read(outs.batch(0, 1))[0];
    int64_t n = big.numel();
    double sa = abs_sum(x), tol = tree_tol(n);
    std::string shape = fmt::format("{} in [0,1]", big.str());
    run.record("sum", "forward", shape, scaled_error(got[0], ref::sum(x), sa), tol);
    run.record("mean", "forward", shape, scaled_error(got[1], ref::mean(x), sa / n), tol);
    double sq = ref::sum_squares({x});
    run.record("sum_squares", "forward", shape, scaled_error(got[2], sq, sq), tol);
    run.record("all_finite", "forward", shape, got[3] == 1.0f ? 0.0 : 1.0, 0.0);
    // The broadcast backward over the same length: past 65,535 workgroups of 256 in the
    // full suite, so the dispatch folds into x and z (engine/ops/grid.h).
    {
      Tensor g = run.input(ref::RefTensor(Shape{1, 1, 1, 1}, 0.75));
      Tensor dx = run.output(big);
      Recorder rb(ctx);
      ops::sum_backward(rb, g, dx, false);
      rb.run();
      std::vector<float> d = run.read(dx);
      double e = 0;
      for (float v : d) e = std::max(e, std::isfinite(v) ? std::abs(v - 0.75) : 1e30);
      run.record("sum", "backward", big.str() + " folded grid", e, 0.0);
    }
    bool same = std::memcmp(got.data(), again.data(), 4 * got.size()) == 0 &&
                std::memcmp(&got[0], &third, 4) == 0;
    run.record("sum", "determinism", shape + " replay+rerecord", same ? 0.0 : 1.0, 0.0);

    // all_finite must find a single NaN / +Inf / -Inf anywhere (here: near the end).
    const float specials[] = {std::numeric_limits<float>::quiet_NaN(),
                              std::numeric_limits<float>::infinity(),
                              -std::numeric_limits<float>::infinity()};
    const char* names[] = {"NaN", "+Inf", "-Inf"};
    for (int i = 0; i < 3; ++i) {
      int64_t at = n - 1 - int64_t(run.rng().next() % 1000);
      Tensor one = tx.reshaped(Shape{1, int(n), 1, 1}).channels(int(at), 1);
      upload(ctx, one, &specials[i]);
      Tensor flag = run.output(Shape{1, 1, 1, 1});
      Recorder rf(ctx);
      ops::all_finite(rf, {tx}, flag, scratch);
      rf.run();
      run.record("all_finite", "forward", fmt::format("{} one {} at {}", big.str(), names[i], at),
                 run.read(flag)[0] == 0.0f ? 0.0 : 1.0, 0.0);
      float keep = float(x.d[size_t(at)]);
      upload(ctx, one, &keep);
    }
  }

  // A big view (channel slice, plane by plane, each plane past the limit on its own), with
  // a broadcast mask and the per-sample sums.
  {
    Shape s = run.quick() ? Shape{2, 3, 300, 300} : Shape{2, 3, 1024, 1024};
    ref::RefTensor x = run.rng().tensor(s, 0, 1), m = run.rng().tensor({s.n, 1, s.h, s.w}, 0, 1);
    Tensor tx = run.input(x, 2), tm = run.input(m, 1);
    Tensor scratch = scratch_for(ops::reduce_scratch_size(tx));
    Tensor outs = run.output(Shape{2, 1, 1, 1}), per = run.output(Shape{s.n, 1, 1, 1});
    Recorder rec(ctx);
    ops::sum(rec, tx, outs.batch(0, 1), scratch);
    ops::weighted_sum(rec, tx, tm, outs.batch(1, 1), scratch);
    ops::sum_per_sample(rec, tx, per, scratch);
    rec.run();
    std::vector<float> got = run.read(outs), got_per = run.read(per);
    std::string shape = s.str() + " view in [0,1]";
    double tol = tree_tol(s.numel());
    run.record("sum", "forward", shape, scaled_error(got[0], ref::sum(x), ref::sum(x)), tol);
    double ws = ref::weighted_sum(x, m);
    run.record("weighted_sum", "forward", shape + " mask", scaled_error(got[1], ws, ws), tol);
    std::vector<double> want = ref::sum_per_sample(x);
    double e = 0;
    for (int i = 0; i < s.n; ++i) e = std::max(e, scaled_error(got_per[i], want[i], want[i]));
    run.record("sum_per_sample", "forward", shape, e, tree_tol(s.numel() / s.n));
  }
}

}  // namespace occ::conf

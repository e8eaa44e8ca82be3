// Conformance: bilinear backward warp W(X, V) (forward, gradient by X, gradient by V) and the
// boundary dilated warp (forward with validity mask, gradient by V), against the double
// reference. Flows: random fractional ones, zero and integer flows (positions exactly on
// integers: the floor / forward-difference convention of SPEC §1), flows that leave the
// frame, and for the gradient by X a field that piles a 260 x 260 plane (67,600 output
// pixels) onto 4 X pixels, so any per-invocation gather or scatter loop over the
// contributors of one X pixel would cross lavapipe's 65,535-iteration limit. Odd sizes,
// C not a multiple of 4, batch > 1, views for inputs and outputs, poisoned outputs,
// accumulate, determinism of the scatter, NaN propagation.
#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "conformance/harness.h"
#include "engine/ops/warp.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "reference/warp_ref.h"

namespace occ::conf {
namespace {

enum class Flow { Random, Zero, Integer, Mixed, Converge };

const char* flow_name(Flow f) {
  switch (f) {
    case Flow::Random:
      return "random";
    case Flow::Zero:
      return "zero";
    case Flow::Integer:
      return "integer";
    case Flow::Mixed:
      return "mixed";
    case Flow::Converge:
      return "converge";
  }
  return "?";
}

// A float32-representable flow field N x 2 x H x W. Random: uniform in [-range, range] with
// the fraction kept >= 0.01 away from integers (no kink within any FD step); Integer:
// whole numbers in [-range, range]; Mixed: each pixel random or integer; Converge: every
// pixel sent to within [cx, cx + 1) x [cy, cy + 1) of the centre.
ref::RefTensor make_flow(ref::Rng& rng, Shape fs, Flow kind, double range) {
  ref::RefTensor f(fs);
  for (int n = 0; n < fs.n; ++n)
    for (int y = 0; y < fs.h; ++y)
      for (int x = 0; x < fs.w; ++x)
        for (int c = 0; c < 2; ++c) {
          double v = 0;
          const bool integer =
              kind == Flow::Integer || (kind == Flow::Mixed && rng.uniform(0, 1) < 0.5);
          if (kind == Flow::Zero) {
            v = 0;
          } else if (kind == Flow::Converge) {
            const int centre = (c == 0 ? fs.w : fs.h) / 2, p = c == 0 ? x : y;
            v = centre - p + rng.uniform(0.01, 0.99);
          } else if (integer) {
            v = rng.integer(-int(range), int(range));
          } else {
            v = rng.uniform(-range, range);
            const double fr = v - std::floor(v);
            if (fr < 0.01) v += 0.01;
            if (fr > 0.99) v -= 0.01;
          }
          f.at(n, c, y, x) = double(float(v));
        }
  return f;
}

std::vector<double> add(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a);
  for (size_t i = 0; i < r.size(); ++i) r[i] += b[i];
  return r;
}

bool bit_equal(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), 4 * a.size()) == 0;
}

struct Case {
  Shape s;  // N x C x H x W of x (and of y)
  Flow flow;
  double range;
  int pad_in, pad_out;
  bool acc;
};

std::vector<Case> warp_cases(bool quick) {
  if (quick)
    return {{{1, 1, 1, 1}, Flow::Random, 1, 0, 0, false},
            {{2, 3, 7, 5}, Flow::Mixed, 3, 1, 2, true},
            {{1, 5, 9, 6}, Flow::Integer, 4, 0, 1, false},
            {{1, 2, 257, 256}, Flow::Converge, 0, 0, 0, false}};
  return {{{1, 1, 1, 1}, Flow::Random, 1, 0, 0, false},
          {{1, 1, 1, 1}, Flow::Zero, 0, 1, 1, true},
          {{1, 3, 7, 5}, Flow::Zero, 0, 0, 0, false},
          {{1, 3, 7, 5}, Flow::Integer, 3, 2, 3, false},
          {{2, 5, 33, 17}, Flow::Random, 4, 0, 0, true},
          {{2, 5, 33, 17}, Flow::Mixed, 20, 1, 2, false},
          {{3, 2, 16, 12}, Flow::Random, 2, 2, 1, true},
          {{2, 6, 9, 11}, Flow::Integer, 12, 0, 0, true},
          {{1, 64, 20, 18}, Flow::Random, 3, 1, 0, false},
          {{2, 7, 13, 1}, Flow::Mixed, 2, 0, 0, false},
          {{1, 3, 260, 260}, Flow::Converge, 0, 0, 1, true},
          {{1, 2, 257, 256}, Flow::Random, 30, 0, 0, false}};
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(warp) {
  Context& ctx = run.ctx();
  auto& rng = run.rng();

  // 1) Reference backward vs finite differences: central differences on fractional flows,
  //    one-sided (forward) differences on integer flows (the kink convention).
  for (auto [s, p0v] : {std::tuple{Shape{1, 2, 5, 4}, std::vector<double>{}},
                        std::tuple{Shape{2, 3, 6, 5}, std::vector<double>{}},
                        std::tuple{Shape{2, 3, 6, 5}, std::vector<double>{2, 1, 0, 3}}}) {
    const bool bdw = !p0v.empty();
    const Shape xs = bdw ? Shape{s.n, s.c, s.h + 4, s.w + 3} : s;
    ref::RefTensor x = rng.tensor(xs), g = rng.tensor(s);
    std::string shape = fmt::format("{}{}", s.str(), bdw ? " bdw" : "");
    for (Flow kind : {Flow::Random, Flow::Integer}) {
      ref::RefTensor flow = make_flow(rng, {s.n, 2, s.h, s.w}, kind, 3);
      ref::RefTensor dx, dflow;
      ref::warp_backward(g, x, flow, &dx, &dflow, p0v);
      auto f_flow = [&](const std::vector<double>& v) {
        ref::RefTensor t = flow;
        t.d = v;
        return ref::dot(ref::warp_forward(x, t, p0v).d, g.d);
      };
      auto f_x = [&](const std::vector<double>& v) {
        ref::RefTensor t = x;
        t.d = v;
        return ref::dot(ref::warp_forward(t, flow, p0v).d, g.d);
      };
      std::vector<double> num;
      if (kind == Flow::Random) {
        num = ref::finite_difference(f_flow, flow.d, 1e-6);
      } else {
        const double eps = 1e-6, f0 = f_flow(flow.d);
        std::vector<double> v = flow.d;
        for (size_t i = 0; i < v.size(); ++i) {
          v[i] += eps;
          num.push_back((f_flow(v) - f0) / eps);
          v[i] = flow.d[i];
        }
      }
      run.record("warp", kind == Flow::Random ? "ref fd dflow" : "ref fwd-diff dflow",
                 shape + " " + flow_name(kind), ref::fd_error(dflow.d, num), 1e-6);
      run.record("warp", "ref fd dx", shape + " " + flow_name(kind),
                 ref::fd_error(dx.d, ref::finite_difference(f_x, x.d, 1e-6)), 1e-6);
    }
  }

  // 2) The closed-interval validity mask at exact borders: raw row of width 4, crop row of 6.
  {
    const float t = std::ldexp(1.0f, -20);
    ref::RefTensor xr = rng.tensor({1, 1, 1, 4}), flow({1, 2, 1, 6});
    const double u[6] = {0, 2, 1 + t, -3 - t, -4, -2.5};
    for (int x = 0; x < 6; ++x) flow.at(0, 0, 0, x) = u[x];
    const std::vector<double> want = {1, 1, 0, 0, 1, 1};
    ref::RefTensor m;
    ref::warp_forward(xr, flow, {0, 0}, &m);
    ref::RefTensor p0({1, 2, 1, 1});
    Tensor txr = run.input(xr), tf = run.input(flow), tp = run.input(p0);
    Tensor ty = run.output({1, 1, 1, 6}), tm = run.output({1, 1, 1, 6});
    Recorder rec(ctx);
    ops::warp_window_forward(rec, txr, tf, tp, ty, tm);
    rec.run();
    run.record("bdw_warp", "ref mask", "1x1x1x6 borders", ref::rel_error(m.d, want), 0.0);
    run.record("bdw_warp", "mask", "1x1x1x6 borders", ref::rel_error(run.read(tm), want), 0.0);
  }

  // 3) Plain warp: shaders vs reference.
  for (const Case& k : warp_cases(run.quick())) {
    const Shape s = k.s, fs{s.n, 2, s.h, s.w};
    ref::RefTensor x = rng.tensor(s), flow = make_flow(rng, fs, k.flow, k.range);
    ref::RefTensor g = rng.tensor(s);
    std::string shape =
        fmt::format("{} {}{}{}{}", s.str(), flow_name(k.flow), k.pad_in ? " view-in" : "",
                    k.pad_out ? " view-out" : "", k.acc ? " acc" : "");
    Tensor tx = run.input(x, k.pad_in), tf = run.input(flow, k.pad_in);
    Tensor ty = run.output(s, k.pad_out);
    {
      Recorder rec(ctx);
      ops::warp_forward(rec, tx, tf, ty);
      rec.run();
    }
    run.record("warp", "forward", shape,
               ref::rel_error(run.read(ty), ref::warp_forward(x, flow).d));

    ref::RefTensor base_x = rng.tensor(s), base_f = rng.tensor(fs);
    Tensor tg = run.input(g, k.pad_in);
    Tensor tdx = k.acc ? run.input(base_x, k.pad_out) : run.output(s, k.pad_out);
    Tensor tdf = k.acc ? run.input(base_f, k.pad_out) : run.output(fs, k.pad_out);
    Tensor scratch = run.arena().tensor({1, 1, 1, int(ops::warp_backward_scratch_elems(s))});
    Recorder rec(ctx);
    ops::warp_backward(rec, tg, tx, tf, tdx, tdf, k.acc, k.acc, scratch);
    rec.run();
    ref::RefTensor rdx, rdf;
    ref::warp_backward(g, x, flow, &rdx, &rdf);
    std::vector<float> got_dx = run.read(tdx);
    run.record("warp", "grad_x", shape,
               ref::rel_error(got_dx, k.acc ? add(rdx.d, base_x.d) : rdx.d));
    run.record("warp", "grad_flow", shape,
               ref::rel_error(run.read(tdf), k.acc ? add(rdf.d, base_f.d) : rdf.d));
    if (s.hw() > 60000 || s.c == 64) {
      // Determinism: two more recordings, one replayed, give bit-identical gradients by x.
      Tensor tdx2 = run.output(s, k.pad_out), tdx3 = run.output(s, k.pad_out);
      Recorder rec2(ctx), rec3(ctx);
      ops::warp_backward(rec2, tg, tx, tf, tdx2, Tensor(), false, false, scratch);
      ops::warp_backward(rec3, tg, tx, tf, tdx3, Tensor(), false, false, scratch);
      rec2.run();
      std::vector<float> first = run.read(tdx2);
      rec3.run();
      rec2.run();
      bool same = bit_equal(run.read(tdx2), first) && bit_equal(run.read(tdx3), first);
      run.record("warp", "grad_x determinism", shape, same ? 0.0 : 1.0, 0.0);
    }
  }

  // 4) Gradient by x only / by flow only, an all-zero dY plane, and NaN propagation.
  {
    const Shape s{2, 3, 9, 7}, fs{2, 2, 9, 7};
    ref::RefTensor x = rng.tensor(s), flow = make_flow(rng, fs, Flow::Mixed, 3);
    ref::RefTensor g = rng.tensor(s);
    for (int y = 0; y < s.h; ++y)
      for (int xx = 0; xx < s.w; ++xx) g.at(1, 2, y, xx) = 0;  // plane max 0
    ref::RefTensor rdx, rdf;
    ref::warp_backward(g, x, flow, &rdx, &rdf);
    Tensor tx = run.input(x), tf = run.input(flow), tg = run.input(g);
    Tensor tdx = run.output(s, 1), tdf = run.output(fs);
    Tensor scratch = run.arena().tensor({1, 1, 1, int(ops::warp_backward_scratch_elems(s))});
    {
      Recorder rec(ctx);
      ops::warp_backward(rec, tg, tx, tf, tdx, Tensor(), false, false, scratch);
      ops::warp_backward(rec, tg, tx, tf, Tensor(), tdf, false, false);
      rec.run();
    }
    run.record("warp", "grad_x only", s.str() + " zero plane",
               ref::rel_error(run.read(tdx), rdx.d));
    run.record("warp", "grad_flow only", s.str(), ref::rel_error(run.read(tdf), rdf.d));
    // A NaN in plane (0, 1) of dY: that plane of dx is NaN, every other plane still exact.
    ref::RefTensor gn = g;
    gn.at(0, 1, 4, 3) = std::numeric_limits<double>::quiet_NaN();
    upload(ctx, tg, gn.to_float());
    {
      Recorder rec(ctx);
      ops::warp_backward(rec, tg, tx, tf, tdx, Tensor(), false, false, scratch);
      rec.run();
    }
    std::vector<float> v = run.read(tdx);
    double err = 0;
    for (int n = 0; n < s.n; ++n)
      for (int c = 0; c < s.c; ++c)
        for (int64_t i = 0; i < s.hw(); ++i) {
          const size_t at = (size_t(n) * s.c + c) * s.hw() + i;
          if (n == 0 && c == 1)
            err = std::max(err, std::isnan(v[at]) ? 0.0 : 1.0);
          else
            err = std::max(err, std::abs(v[at] - rdx.d[at]) / 2.0);
        }
    run.record("warp", "grad_x nan plane", s.str(), err, 1e-6);
  }

  // 5) Boundary dilated warp vs reference (raw windows bigger than the crop, per-sample p0).
  struct BCase {
    Shape s;
    int mh, mw;  // raw window margins (Hr = H + mh, Wr = W + mw)
    Flow flow;
    double range;
    bool frac_p0;
    int pad;
    bool acc;
  };
  std::vector<BCase> bcases =
      run.quick() ? std::vector<BCase>{{{2, 3, 7, 5}, 4, 6, Flow::Mixed, 4, false, 1, true},
                                       {{1, 1, 1, 1}, 2, 2, Flow::Integer, 2, false, 0, false}}
                  : std::vector<BCase>{{{1, 1, 1, 1}, 2, 2, Flow::Integer, 2, false, 0, false},
                                       {{2, 3, 7, 5}, 4, 6, Flow::Mixed, 4, false, 1, true},
                                       {{3, 3, 33, 17}, 16, 16, Flow::Integer, 10, false, 0, false},
                                       {{2, 5, 16, 12}, 8, 5, Flow::Random, 12, true, 2, false},
                                       {{2, 3, 20, 24}, 0, 0, Flow::Mixed, 6, false, 1, true}};
  for (const BCase& k : bcases) {
    const Shape s = k.s, fs{s.n, 2, s.h, s.w}, ms{s.n, 1, s.h, s.w};
    const Shape rs{s.n, s.c, s.h + k.mh, s.w + k.mw};
    ref::RefTensor xr = rng.tensor(rs), flow = make_flow(rng, fs, k.flow, k.range);
    ref::RefTensor p0({s.n, 2, 1, 1});
    std::vector<double> p0v;
    for (int n = 0; n < s.n; ++n) {
      double ox = rng.integer(0, k.mw), oy = rng.integer(0, k.mh);
      if (k.frac_p0) {
        ox = double(float(ox + rng.uniform(0, 1)));
        oy = double(float(oy + rng.uniform(0, 1)));
      }
      p0.at(n, 0, 0, 0) = ox;
      p0.at(n, 1, 0, 0) = oy;
      p0v.push_back(ox);
      p0v.push_back(oy);
    }
    std::string shape =
        fmt::format("{} raw {}x{} {}{}{}{}", s.str(), rs.h, rs.w, flow_name(k.flow),
                    k.frac_p0 ? " frac-p0" : "", k.pad ? " views" : "", k.acc ? " acc" : "");
    Tensor txr = run.input(xr, k.pad), tf = run.input(flow, k.pad), tp = run.input(p0);
    Tensor ty = run.output(s, k.pad), tm = run.output(ms, k.pad);
    ref::RefTensor g = rng.tensor(s), base = rng.tensor(fs);
    Tensor tg = run.input(g, k.pad);
    Tensor tdf = k.acc ? run.input(base, k.pad) : run.output(fs, k.pad);
    Recorder rec(ctx);
    ops::warp_window_forward(rec, txr, tf, tp, ty, tm);
    ops::warp_window_backward(rec, tg, txr, tf, tp, tdf, k.acc);
    rec.run();
    ref::RefTensor m, rdf;
    ref::RefTensor y = ref::warp_forward(xr, flow, p0v, &m);
    ref::warp_backward(g, xr, flow, nullptr, &rdf, p0v);
    // A fractional p0 rounds once when its fraction is added to the flow's (<= 2^-23 px).
    run.record("bdw_warp", "forward", shape, ref::rel_error(run.read(ty), y.d));
    run.record("bdw_warp", "mask", shape, ref::rel_error(run.read(tm), m.d),
               k.frac_p0 ? 1e-4 : 0.0);
    run.record("bdw_warp", "grad_flow", shape,
               ref::rel_error(run.read(tdf), k.acc ? add(rdf.d, base.d) : rdf.d));
  }

  // 6) p0 = 0 and xraw = the crop: the boundary dilated warp equals the plain warp, bit for bit.
  for (Flow kind : {Flow::Mixed, Flow::Integer}) {
    const Shape s{2, 3, 11, 9}, fs{2, 2, 11, 9};
    ref::RefTensor x = rng.tensor(s), flow = make_flow(rng, fs, kind, 5), g = rng.tensor(s);
    Tensor tx = run.input(x), tf = run.input(flow), tp = run.input(ref::RefTensor({2, 2, 1, 1}));
    Tensor tg = run.input(g);
    Tensor y1 = run.output(s), y2 = run.output(s), m = run.output({2, 1, 11, 9});
    Tensor d1 = run.output(fs), d2 = run.output(fs);
    Recorder rec(ctx);
    ops::warp_forward(rec, tx, tf, y1);
    ops::warp_window_forward(rec, tx, tf, tp, y2, m);
    ops::warp_backward(rec, tg, tx, tf, Tensor(), d1, false, false);
    ops::warp_window_backward(rec, tg, tx, tf, tp, d2, false);
    rec.run();
    const std::string shape = s.str() + " " + flow_name(kind);
    run.record("bdw_warp", "== warp forward", shape, bit_equal(run.read(y1), run.read(y2)) ? 0 : 1,
               0.0);
    run.record("bdw_warp", "== warp dflow", shape, bit_equal(run.read(d1), run.read(d2)) ? 0 : 1,
               0.0);
  }
}

}  // namespace occ::conf

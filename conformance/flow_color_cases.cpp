// Conformance: the Middlebury flow colour coding (viz/flow_color, shaders/viz/flow_color.comp)
// against its CPU definition (reference/flow_color_ref), to the byte (tol 0), and that
// definition against the classic double-precision formula (within one level).
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "conformance/harness.h"
#include "engine/runtime/recorder.h"
#include "reference/flow_color_ref.h"
#include "viz/flow_color.h"

namespace occ::conf {
namespace {

// max |got - want| in 0..255 levels; infinity on a NaN or a size mismatch.
double byte_error(const std::vector<float>& got, const std::vector<double>& want) {
  if (got.size() != want.size()) return std::numeric_limits<double>::infinity();
  double e = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    if (!std::isfinite(got[i])) return std::numeric_limits<double>::infinity();
    e = std::max(e, std::fabs(double(got[i]) - want[i]));
  }
  return e;
}

// A polar field: every hue (n_angle directions, the four cardinal ones exact) times every
// magnitude 0 .. 3 max_flow (incl. exactly max_flow), plus a last row of special pixels:
// NaN, +-inf, 1e10 (unknown), 1e9 (still known), -0, denormals, 1e-30, huge but known.
ref::RefTensor polar_field(int n_angle, int n_mag, double max_flow, ref::RefTensor* valid) {
  ref::RefTensor f({1, 2, n_mag + 1, n_angle});
  *valid = ref::RefTensor({1, 1, n_mag + 1, n_angle}, 1.0);
  for (int j = 0; j < n_mag; ++j) {
    double r = (j == n_mag - 1) ? max_flow : 3.0 * max_flow * j / (n_mag - 2);
    for (int i = 0; i < n_angle; ++i) {
      double t = 2 * std::numbers::pi * i / n_angle;
      double u = r * std::cos(t), v = r * std::sin(t);
      if (i % (n_angle / 4) == 0) {  // exact cardinal directions (no cos/sin rounding)
        int q = i / (n_angle / 4);
        u = q == 0 ? r : q == 2 ? -r : 0.0;
        v = q == 1 ? r : q == 3 ? -r : 0.0;
      }
      f.at(0, 0, j, i) = float(u);
      f.at(0, 1, j, i) = float(v);
    }
  }
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = INFINITY;
  const float specials[][2] = {{nan, 1},         {1, nan},      {inf, 0},    {0, -inf},
                               {1e10f, 0},       {0, -1e10f},   {1e9f, 1},   {-1e9f, -1e9f},
                               {-0.0f, 0},       {0, -0.0f},    {1e-40f, 0}, {0, -1e-39f},
                               {1e-30f, 1e-30f}, {3e8f, -2e8f}, {5, -0.0f},  {-0.0f, -0.0f}};
  int row = n_mag;
  for (int i = 0; i < n_angle; ++i) {
    const auto& sp = specials[i % 16];
    f.at(0, 0, row, i) = sp[0];
    f.at(0, 1, row, i) = sp[1];
    valid->at(0, 0, row, i) = (i / 16) % 5 == 4 ? 0.0 : 1.0;  // some masked out as well
  }
  return f;
}

// The fixed-point definition against the classic formula, away from its discontinuities.
double classic_error(const ref::RefTensor& flow, const ref::RefTensor* valid, float max_flow,
                     const ref::RefTensor& exact, int* compared) {
  double e = 0;
  *compared = 0;
  const Shape& s = flow.s;
  for (int n = 0; n < s.n; ++n)
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x) {
        double u = flow.at(n, 0, y, x), v = flow.at(n, 1, y, x);
        bool ok = !valid || valid->at(n, 0, y, x) > 0.5;
        double rad = std::hypot(u, v) / max_flow;
        // The classic seam at a = +-1 ("right"): v = -0 or v slightly < 0 lands on colour
        // 54 there, while v = +0 is red (colour 0); the definition makes v = +-0 red.
        bool seam = u > 0 && std::fabs(std::atan2(v, u)) < 1e-5 && (v != 0 || std::signbit(v));
        if (ok && std::isfinite(rad) && (seam || std::fabs(rad - 1) < 1e-4)) continue;
        auto c = ref::flow_color_classic(u, v, ok, max_flow);
        for (int b = 0; b < 3; ++b)
          e = std::max(e, std::fabs(std::floor(c[b] + 0.5) - exact.at(n, b, y, x)));
        ++*compared;
      }
  return e;
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(flow_color) {
  Context& ctx = run.ctx();
  // 1. Every hue and magnitude, the special values, several normalisations.
  int n_angle = run.quick() ? 360 : 1440, n_mag = run.quick() ? 24 : 64;
  for (float max_flow : {1.0f, 7.3f, 1e-3f, 250.0f}) {
    ref::RefTensor valid;
    ref::RefTensor f = polar_field(n_angle, n_mag, max_flow, &valid);
    for (bool mask : {true, false}) {
      Tensor tf = run.input(f), tm = mask ? run.input(valid) : Tensor();
      Tensor ty = run.output({1, 3, f.s.h, f.s.w});
      Recorder rec(ctx);
      viz::flow_color(rec, tf, tm, ty, max_flow);
      rec.run();
      ref::RefTensor want = ref::flow_color(f, mask ? &valid : nullptr, max_flow);
      std::string shape =
          fmt::format("polar {}x{} max {}{}", n_angle, n_mag, max_flow, mask ? " mask" : "");
      run.record("flow_color", "forward", shape, byte_error(run.read(ty), want.d), 0.0);
      if (mask) {
        int compared = 0;
        double e = classic_error(f, &valid, max_flow, want, &compared);
        run.record("flow_color", "vs classic", shape, e, 1.0, fmt::format("{} pixels", compared));
      }
    }
  }
  // 2. Random fields over odd shapes, batches, views in and out, with and without a mask.
  std::vector<Shape> shapes = {{1, 2, 1, 1}, {1, 2, 7, 5}, {2, 2, 33, 17}, {3, 2, 20, 64}};
  if (run.quick()) shapes = {{1, 2, 1, 1}, {2, 2, 7, 5}};
  for (Shape s : shapes) {
    for (int pad : {0, 2}) {
      for (bool mask : {false, true}) {
        float max_flow = float(run.rng().uniform(0.5, 20.0));
        ref::RefTensor f = run.rng().tensor(s, -2.5 * max_flow, 2.5 * max_flow);
        ref::RefTensor valid({s.n, 1, s.h, s.w});
        for (auto& m : valid.d) m = run.rng().uniform(0, 1) < 0.8 ? 1.0 : 0.0;
        Tensor tf = run.input(f, pad), tm = mask ? run.input(valid, pad) : Tensor();
        Tensor ty = run.output({s.n, 3, s.h, s.w}, pad);
        Recorder rec(ctx);
        viz::flow_color(rec, tf, tm, ty, max_flow);
        rec.run();
        ref::RefTensor want = ref::flow_color(f, mask ? &valid : nullptr, max_flow);
        std::string shape = fmt::format("{}{}{}", s.str(), pad ? " view" : "", mask ? " mask" : "");
        run.record("flow_color", "forward", shape, byte_error(run.read(ty), want.d), 0.0);
        int compared = 0;
        run.record("flow_color", "vs classic", shape,
                   classic_error(f, mask ? &valid : nullptr, max_flow, want, &compared), 1.0);
      }
    }
  }
}

}  // namespace occ::conf

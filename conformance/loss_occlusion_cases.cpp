// Conformance: occlusion masks M and in-frame M_Omega (SPEC §3; no gradient).
//
// The masks are thresholds, so a float32 kernel and the double reference may disagree
// where the compare is a near-tie. A pixel counts as a mismatch only where the reference
// is unambiguous: |lhs - rhs| > 1e-4 (1 + rhs) for M, and additionally the sample position
// is not within 1e-4 px (but off) the closed frame's edge for M_Omega (float32 rounding of
// x + u is ~1e-5 px at these sizes). Exact ties built into the inputs are exact in float
// too and are compared, not skipped: integer flows land exactly on pixels and exactly on
// the frame edge (margin 0: x + u = W - 1 is representable, so the float sum is exact),
// and with alpha1 = alpha2 = 0 a consistent pair gives lhs = rhs = 0 (0 > 0 is false in
// both). Tolerance: zero mismatches.
#include <fmt/format.h>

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

enum class FlowKind { Uniform, Consistent, Integer };

ref::RefTensor make_flow(ref::Rng& rng, Shape s, FlowKind kind) {
  const int half = s.n / 2;
  double range = 0.4 * std::max(s.h, s.w) + 0.5;
  ref::RefTensor f(s);
  if (kind == FlowKind::Uniform) return rng.tensor(s, -range, range);
  for (int n = 0; n < half; ++n) {
    // A smooth forward flow; the backward flow is its negation plus noise, so the check
    // gives a mix of occluded and visible pixels.
    double u0 = rng.uniform(-range, range) / 2, v0 = rng.uniform(-range, range) / 2;
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x) {
        double u = u0 + 0.05 * x + rng.uniform(-0.3, 0.3),
               v = v0 - 0.03 * y + rng.uniform(-0.3, 0.3);
        double bu = -u + rng.uniform(-0.8, 0.8), bv = -v + rng.uniform(-0.8, 0.8);
        if (kind == FlowKind::Integer) {
          u = std::round(u);
          v = std::round(v);
          bu = rng.uniform(0, 1) < 0.5 ? -u : std::round(bu);
          bv = std::round(bv);
        }
        f.at(n, 0, y, x) = double(float(u));
        f.at(n, 1, y, x) = double(float(v));
        f.at(n + half, 0, y, x) = double(float(bu));
        f.at(n + half, 1, y, x) = double(float(bv));
      }
  }
  return f;
}

void occlusion_case(SuiteRun& run, Shape s, FlowKind kind, double a1, double a2, int pad) {
  ref::RefTensor f = make_flow(run.rng(), s, kind);
  ref::OcclusionRef want = ref::occlusion_masks(f, a1, a2);
  Shape ms{s.n, 1, s.h, s.w};
  Tensor tf = run.input(f, pad), m = run.output(ms, pad), mo = run.output(ms, pad);
  Recorder rec(run.ctx());
  net::occlusion_masks(rec, tf, float(a1), float(a2), m, mo);
  rec.run();
  std::vector<float> gm = run.read(m), gmo = run.read(mo);
  int64_t bad_m = 0, bad_mo = 0, ambiguous = 0, occluded = 0, in_frame_occ = 0;
  for (size_t i = 0; i < gm.size(); ++i) {
    if (!(gm[i] == 0.0f || gm[i] == 1.0f)) ++bad_m;  // NaN or garbage: always wrong
    if (!(gmo[i] == 0.0f || gmo[i] == 1.0f)) ++bad_mo;
    double lhs = want.lhs.d[i], rhs = want.rhs.d[i];
    bool tie = std::abs(lhs - rhs) <= 1e-4 * (1 + rhs) && !(lhs == 0 && rhs == 0);
    double margin = want.frame_margin.d[i];
    bool edge = margin != 0 && std::abs(margin) <= 1e-4;
    occluded += want.occ.d[i] > 0;
    in_frame_occ += want.occ_in_frame.d[i] > 0;
    if (tie || edge) ++ambiguous;
    if (!tie && gm[i] != float(want.occ.d[i])) ++bad_m;
    if (!tie && !edge && gmo[i] != float(want.occ_in_frame.d[i])) ++bad_mo;
  }
  static const char* kname[] = {"uniform", "consistent", "integer"};
  std::string shape =
      fmt::format("{} {} a={},{}{}", s.str(), kname[int(kind)], a1, a2, pad ? " view" : "");
  std::string note = fmt::format("{} of {} occluded, {} in frame, {} near-tie skipped", occluded,
                                 gm.size(), in_frame_occ, ambiguous);
  run.record("occlusion", "M", shape, double(bad_m), 0.0, note);
  run.record("occlusion", "M_omega", shape, double(bad_mo), 0.0, note);
}

}  // namespace

OCCFLOW_CONFORMANCE_SUITE(loss_occlusion) {
  std::vector<Shape> shapes =
      run.quick() ? std::vector<Shape>{{2, 2, 1, 1}, {4, 2, 7, 5}, {2, 2, 64, 48}}
                  : std::vector<Shape>{{2, 2, 1, 1},   {2, 2, 7, 5},  {4, 2, 33, 17},
                                       {2, 2, 64, 48}, {4, 2, 5, 40}, {4, 2, 128, 128}};
  int k = 0;
  for (Shape s : shapes)
    for (FlowKind kind : {FlowKind::Uniform, FlowKind::Consistent, FlowKind::Integer}) {
      int pad = k % 2 ? 1 : 0;
      occlusion_case(run, s, kind, 0.05, 0.5, pad);
      if (k % 3 == 0) occlusion_case(run, s, kind, 0.1, 1.0, 1 - pad);
      if (kind == FlowKind::Integer && k % 2 == 0) occlusion_case(run, s, kind, 0.0, 0.0, pad);
      ++k;
    }
}

}  // namespace occ::conf

#pragma once
// Helpers shared by the loss conformance suites (conformance/loss_*_cases.cpp).
#include <fmt/format.h>

#include <cmath>
#include <string>

#include "conformance/harness.h"
#include "reference/loss_ref.h"
#include "reference/ref_tensor.h"

namespace occ::conf::loss_cases {

// A 1-channel weight mask: binary (about 30 % zeros) or continuous in [0, 1].
inline ref::RefTensor random_mask(ref::Rng& rng, Shape s, bool binary) {
  ref::RefTensor m = rng.tensor(Shape{s.n, 1, s.h, s.w}, 0.0, 1.0);
  if (binary)
    for (auto& v : m.d) v = v < 0.3 ? 0.0 : 1.0;
  return m;
}

// |got - want| / (|want| + 1e-6) for scalars.
inline double scalar_error(double got, double want) {
  if (!std::isfinite(got)) return INFINITY;
  return std::abs(got - want) / (std::abs(want) + 1e-6);
}

// A normalised term's `norm` (loss/kernels.h: normalisers f, b, numerators f, b) against
// the reference sums: two records, "norm" and "numerators".
inline void record_term_sums(SuiteRun& run, const std::string& op, const std::string& shape,
                             const std::vector<float>& norm, const ref::TermSums& want) {
  run.record(op, "norm", shape,
             std::max(scalar_error(norm[0], want.den[0] + 1e-6),
                      scalar_error(norm[1], want.den[1] + 1e-6)));
  run.record(op, "numerators", shape,
             std::max(scalar_error(norm[2], want.num[0]), scalar_error(norm[3], want.num[1])));
}

// A smooth random image in [0, 1] (so census differences fall into t's linear range) plus
// per-pixel noise of amplitude `noise`, rounded to float.
inline ref::RefTensor smooth_image(ref::Rng& rng, Shape s, double noise) {
  ref::RefTensor t(s);
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < s.c; ++c) {
      double fx = rng.uniform(0.05, 0.4), fy = rng.uniform(0.05, 0.4), ph = rng.uniform(0, 6);
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          double v =
              0.5 + 0.3 * std::sin(fx * x + ph) * std::cos(fy * y) + noise * rng.uniform(-1, 1);
          t.at(n, c, y, x) = double(float(std::clamp(v, 0.0, 1.0)));
        }
    }
  return t;
}

inline std::string view_tag(int pad, bool acc) {
  return fmt::format("{}{}", pad ? " view" : "", acc ? " acc" : "");
}

}  // namespace occ::conf::loss_cases

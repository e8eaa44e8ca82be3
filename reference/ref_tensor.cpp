#include "reference/ref_tensor.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ::ref {

RefTensor RefTensor::from_float(Shape s, const std::vector<float>& v) {
  RefTensor t(s);
  for (size_t i = 0; i < t.d.size() && i < v.size(); ++i) t.d[i] = v[i];
  return t;
}

template <class T>
static double rel_error_impl(const std::vector<T>& got, const std::vector<double>& want) {
  if (got.size() != want.size()) return std::numeric_limits<double>::infinity();
  double maxref = 0, maxdiff = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    if (!std::isfinite(double(got[i]))) return std::numeric_limits<double>::infinity();
    maxref = std::max(maxref, std::abs(want[i]));
    maxdiff = std::max(maxdiff, std::abs(double(got[i]) - want[i]));
  }
  return maxdiff / (maxref + 1e-6);
}

double rel_error(const std::vector<float>& got, const std::vector<double>& want) {
  return rel_error_impl(got, want);
}
double rel_error(const std::vector<double>& got, const std::vector<double>& want) {
  return rel_error_impl(got, want);
}

std::vector<double> finite_difference(const std::function<double(const std::vector<double>&)>& f,
                                      std::vector<double> x, double eps, int samples,
                                      uint64_t seed) {
  std::vector<double> g(x.size(), std::numeric_limits<double>::quiet_NaN());
  auto one = [&](size_t i) {
    double keep = x[i];
    x[i] = keep + eps;
    double fp = f(x);
    x[i] = keep - eps;
    double fm = f(x);
    x[i] = keep;
    g[i] = (fp - fm) / (2 * eps);
  };
  if (samples <= 0 || size_t(samples) >= x.size()) {
    for (size_t i = 0; i < x.size(); ++i) one(i);
  } else {
    Rng rng(seed);
    for (int k = 0; k < samples; ++k) one(size_t(rng.next() % x.size()));
  }
  return g;
}

double fd_error(const std::vector<double>& analytic, const std::vector<double>& numeric) {
  std::vector<double> a, n;
  for (size_t i = 0; i < numeric.size() && i < analytic.size(); ++i)
    if (!std::isnan(numeric[i])) {
      a.push_back(analytic[i]);
      n.push_back(numeric[i]);
    }
  if (analytic.size() != numeric.size()) return std::numeric_limits<double>::infinity();
  return rel_error(a, n);
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) s += a[i] * b[i];
  return s;
}

}  // namespace occ::ref

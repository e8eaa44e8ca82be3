#include "reference/moments_norm_ref.h"

#include <cmath>

namespace occ::ref {
namespace {

// The values of sample n of t (one contiguous run in NCHW).
size_t per_sample(const RefTensor& t) {
  return size_t(t.s.c) * t.s.h * t.s.w;
}

}  // namespace

MomentsNormOut moments_norm_forward(const RefTensor& a, const RefTensor& b, double eps) {
  MomentsNormOut o{RefTensor(a.s), RefTensor(b.s), {}, {}};
  const size_t m = per_sample(a);
  for (int n = 0; n < a.s.n; ++n) {
    const double* pa = a.d.data() + n * m;
    const double* pb = b.d.data() + n * m;
    double sum = 0.0;
    for (size_t i = 0; i < m; ++i) sum += pa[i] + pb[i];
    const double mu = sum / double(2 * m);
    double ss = 0.0;
    for (size_t i = 0; i < m; ++i) ss += (pa[i] - mu) * (pa[i] - mu) + (pb[i] - mu) * (pb[i] - mu);
    const double rstd = 1.0 / std::sqrt(ss / double(2 * m) + eps);
    for (size_t i = 0; i < m; ++i) {
      o.ya.d[n * m + i] = (pa[i] - mu) * rstd;
      o.yb.d[n * m + i] = (pb[i] - mu) * rstd;
    }
    o.mu.push_back(mu);
    o.rstd.push_back(rstd);
  }
  return o;
}

void moments_norm_backward(const RefTensor& a, const RefTensor& b, const RefTensor& ga,
                           const RefTensor& gb, RefTensor* da, RefTensor* db, double eps) {
  MomentsNormOut f = moments_norm_forward(a, b, eps);
  const size_t m = per_sample(a);
  const double cnt = double(2 * m);
  if (da) *da = RefTensor(a.s);
  if (db) *db = RefTensor(b.s);
  for (int n = 0; n < a.s.n; ++n) {
    const double mu = f.mu[n], rstd = f.rstd[n];
    // y = (x - mu) * s with s = (var + eps)^(-1/2):
    //   dL/dmu  = -s * sum g   (the explicit path; var's own dependence on mu sums to 0)
    //   dL/dvar = sum g (x - mu) * (-1/2) s^3
    //   dx = g s + dL/dmu / cnt + dL/dvar * 2 (x - mu) / cnt.
    double sg = 0.0, sgx = 0.0;
    for (size_t i = 0; i < m; ++i) {
      const size_t k = n * m + i;
      sg += ga.d[k] + gb.d[k];
      sgx += ga.d[k] * (a.d[k] - mu) + gb.d[k] * (b.d[k] - mu);
    }
    const double dmu = -rstd * sg;
    const double dvar = -0.5 * rstd * rstd * rstd * sgx;
    for (size_t i = 0; i < m; ++i) {
      const size_t k = n * m + i;
      if (da) da->d[k] = ga.d[k] * rstd + dmu / cnt + dvar * 2.0 * (a.d[k] - mu) / cnt;
      if (db) db->d[k] = gb.d[k] * rstd + dmu / cnt + dvar * 2.0 * (b.d[k] - mu) / cnt;
    }
  }
}

}  // namespace occ::ref

#include "reference/reduce_ref.h"

#include <cmath>

namespace occ::ref {
namespace {

double weight(const RefTensor& w, int n, int c, int y, int x) {
  return w.at(n, w.s.c == 1 ? 0 : c, y, x);
}

}  // namespace

double sum(const RefTensor& x) {
  double s = 0;
  for (double v : x.d) s += v;
  return s;
}

double mean(const RefTensor& x) {
  return sum(x) / double(x.d.size());
}

double weighted_sum(const RefTensor& x, const RefTensor& w) {
  double s = 0;
  for (int n = 0; n < x.s.n; ++n)
    for (int c = 0; c < x.s.c; ++c)
      for (int y = 0; y < x.s.h; ++y)
        for (int i = 0; i < x.s.w; ++i) s += x.at(n, c, y, i) * weight(w, n, c, y, i);
  return s;
}

double weighted_mean(const RefTensor& x, const RefTensor& w, double eps) {
  return weighted_sum(x, w) / (sum(w) + eps);
}

std::vector<double> sum_per_sample(const RefTensor& x) {
  std::vector<double> s(size_t(x.s.n), 0.0);
  for (int n = 0; n < x.s.n; ++n)
    for (int c = 0; c < x.s.c; ++c)
      for (int y = 0; y < x.s.h; ++y)
        for (int i = 0; i < x.s.w; ++i) s[size_t(n)] += x.at(n, c, y, i);
  return s;
}

double sum_squares(const std::vector<RefTensor>& xs) {
  double s = 0;
  for (const RefTensor& x : xs)
    for (double v : x.d) s += v * v;
  return s;
}

bool all_finite(const std::vector<RefTensor>& xs) {
  for (const RefTensor& x : xs)
    for (double v : x.d)
      if (!std::isfinite(v)) return false;
  return true;
}

RefTensor sum_backward(double g, Shape s) {
  return RefTensor(s, g);
}

RefTensor mean_backward(double g, Shape s) {
  return RefTensor(s, g / double(s.numel()));
}

RefTensor weighted_sum_backward(double g, const RefTensor& w, Shape s) {
  RefTensor dx(s);
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < s.c; ++c)
      for (int y = 0; y < s.h; ++y)
        for (int i = 0; i < s.w; ++i) dx.at(n, c, y, i) = g * weight(w, n, c, y, i);
  return dx;
}

RefTensor weighted_mean_backward(double g, const RefTensor& w, Shape s, double eps) {
  return weighted_sum_backward(g / (sum(w) + eps), w, s);
}

}  // namespace occ::ref

#pragma once
// Double-precision host tensors for the CPU references, and the numeric checks the
// conformance suites share (relative error, central finite differences).
#include <cstdint>
#include <functional>
#include <vector>

#include "base/rng.h"
#include "engine/runtime/tensor.h"

namespace occ::ref {

struct RefTensor {
  Shape s;
  std::vector<double> d;
  RefTensor() = default;
  explicit RefTensor(Shape shape, double v = 0.0) : s(shape), d(size_t(shape.numel()), v) {}
  double& at(int n, int c, int y, int x) { return d[idx(n, c, y, x)]; }
  double at(int n, int c, int y, int x) const { return d[idx(n, c, y, x)]; }
  // Zero outside the spatial extent (zero padding).
  double get0(int n, int c, int y, int x) const {
    return (y < 0 || x < 0 || y >= s.h || x >= s.w) ? 0.0 : d[idx(n, c, y, x)];
  }
  size_t idx(int n, int c, int y, int x) const {
    return ((size_t(n) * s.c + c) * s.h + y) * s.w + x;
  }
  std::vector<float> to_float() const { return {d.begin(), d.end()}; }
  static RefTensor from_float(Shape s, const std::vector<float>& v);
};

// The test inputs' view of the project's generator (base/rng.h): uniform values default
// to [-1, 1), integers and whole tensors. Every case draws fresh inputs from it.
class Rng {
 public:
  explicit Rng(uint64_t seed) : g_(seed) {}
  double uniform(double lo = -1.0, double hi = 1.0) { return g_.uniform(lo, hi); }
  int integer(int lo, int hi) { return int(g_.uniform_int(lo, hi)); }  // [lo, hi]
  RefTensor tensor(Shape s, double lo = -1.0, double hi = 1.0) {
    RefTensor t(s);
    for (auto& v : t.d) v = float(uniform(lo, hi));  // representable in float32 exactly
    return t;
  }
  uint64_t next() { return g_.next(); }

 private:
  occ::Rng g_;
};

// max|got - want| / (max|want| + 1e-6); infinity if got has a NaN/Inf or sizes differ.
double rel_error(const std::vector<float>& got, const std::vector<double>& want);
double rel_error(const std::vector<double>& got, const std::vector<double>& want);

// Central finite differences of a scalar function f at x: d f / d x_i for every i (or for
// `samples` random indices when samples > 0, others left NaN and skipped by fd_error).
std::vector<double> finite_difference(const std::function<double(const std::vector<double>&)>& f,
                                      std::vector<double> x, double eps = 1e-6, int samples = 0,
                                      uint64_t seed = 1);
// Relative error of an analytic gradient against finite differences (NaN entries skipped).
double fd_error(const std::vector<double>& analytic, const std::vector<double>& numeric);

// sum(y * g): the scalar whose gradient by y is g, used to check backward references.
double dot(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace occ::ref

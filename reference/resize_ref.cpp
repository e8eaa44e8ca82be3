#include "reference/resize_ref.h"

#include <algorithm>
#include <cmath>

namespace occ::ref {
namespace {

struct Tap {
  int i0, i1;
  double l1;
};
Tap tap(int o, double factor, int in) {
  double s = std::max(0.0, (o + 0.5) / factor - 0.5);
  int f = int(std::floor(s));
  int i0 = std::min(f, in - 1);
  return {i0, std::min(i0 + 1, in - 1), s - f};
}
double value_scale(bool flow, int c, double fy, double fx) {
  if (!flow) return 1.0;
  return c == 0 ? fx : (c == 1 ? fy : 1.0);
}

}  // namespace

RefTensor resize(const RefTensor& x, Shape out, double fy, double fx, bool flow) {
  RefTensor y(out);
  for (int n = 0; n < out.n; ++n)
    for (int c = 0; c < out.c; ++c)
      for (int oy = 0; oy < out.h; ++oy)
        for (int ox = 0; ox < out.w; ++ox) {
          Tap ty = tap(oy, fy, x.s.h), tx = tap(ox, fx, x.s.w);
          double v =
              (1 - ty.l1) *
                  ((1 - tx.l1) * x.at(n, c, ty.i0, tx.i0) + tx.l1 * x.at(n, c, ty.i0, tx.i1)) +
              ty.l1 * ((1 - tx.l1) * x.at(n, c, ty.i1, tx.i0) + tx.l1 * x.at(n, c, ty.i1, tx.i1));
          y.at(n, c, oy, ox) = v * value_scale(flow, c, fy, fx);
        }
  return y;
}

RefTensor resize_backward(const RefTensor& dy, Shape in, double fy, double fx, bool flow) {
  RefTensor dx(in);
  for (int n = 0; n < dy.s.n; ++n)
    for (int c = 0; c < dy.s.c; ++c)
      for (int oy = 0; oy < dy.s.h; ++oy)
        for (int ox = 0; ox < dy.s.w; ++ox) {
          Tap ty = tap(oy, fy, in.h), tx = tap(ox, fx, in.w);
          double g = dy.at(n, c, oy, ox) * value_scale(flow, c, fy, fx);
          dx.at(n, c, ty.i0, tx.i0) += (1 - ty.l1) * (1 - tx.l1) * g;
          dx.at(n, c, ty.i0, tx.i1) += (1 - ty.l1) * tx.l1 * g;
          dx.at(n, c, ty.i1, tx.i0) += ty.l1 * (1 - tx.l1) * g;
          dx.at(n, c, ty.i1, tx.i1) += ty.l1 * tx.l1 * g;
        }
  return dx;
}

}  // namespace occ::ref

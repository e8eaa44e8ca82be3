#include "reference/warp_ref.h"

#include <cmath>

namespace occ::ref {
namespace {

struct Pos {
  int x0, y0;
  double fx, fy;
};

Pos position(const std::vector<double>& p0, int n, int px, int py, double u, double v) {
  const double qx = (p0.empty() ? 0.0 : p0[2 * n]) + px + u;
  const double qy = (p0.empty() ? 0.0 : p0[2 * n + 1]) + py + v;
  const double x0 = std::floor(qx), y0 = std::floor(qy);
  return {int(x0), int(y0), qx - x0, qy - y0};
}

}  // namespace

double bilinear_sample(const RefTensor& x, int n, int c, double qx, double qy) {
  const double x0 = std::floor(qx), y0 = std::floor(qy);
  const double fx = qx - x0, fy = qy - y0;
  const int ix = int(x0), iy = int(y0);
  return (1 - fy) * ((1 - fx) * x.get0(n, c, iy, ix) + fx * x.get0(n, c, iy, ix + 1)) +
         fy * ((1 - fx) * x.get0(n, c, iy + 1, ix) + fx * x.get0(n, c, iy + 1, ix + 1));
}

RefTensor warp_forward(const RefTensor& x, const RefTensor& flow, const std::vector<double>& p0,
                       RefTensor* mask) {
  const Shape& fs = flow.s;
  RefTensor y({fs.n, x.s.c, fs.h, fs.w});
  if (mask) *mask = RefTensor({fs.n, 1, fs.h, fs.w});
  for (int n = 0; n < fs.n; ++n)
    for (int py = 0; py < fs.h; ++py)
      for (int px = 0; px < fs.w; ++px) {
        const double qx = (p0.empty() ? 0.0 : p0[2 * n]) + px + flow.at(n, 0, py, px);
        const double qy = (p0.empty() ? 0.0 : p0[2 * n + 1]) + py + flow.at(n, 1, py, px);
        for (int c = 0; c < x.s.c; ++c) y.at(n, c, py, px) = bilinear_sample(x, n, c, qx, qy);
        if (mask)
          mask->at(n, 0, py, px) =
              (qx >= 0 && qx <= x.s.w - 1 && qy >= 0 && qy <= x.s.h - 1) ? 1.0 : 0.0;
      }
  return y;
}

void warp_backward(const RefTensor& dy, const RefTensor& x, const RefTensor& flow, RefTensor* dx,
                   RefTensor* dflow, const std::vector<double>& p0) {
  const Shape& fs = flow.s;
  if (dx) *dx = RefTensor(x.s);
  if (dflow) *dflow = RefTensor(fs);
  for (int n = 0; n < fs.n; ++n)
    for (int py = 0; py < fs.h; ++py)
      for (int px = 0; px < fs.w; ++px) {
        const Pos q = position(p0, n, px, py, flow.at(n, 0, py, px), flow.at(n, 1, py, px));
        // The four neighbours (x0 + a, y0 + b) and their weights.
        const int nx[4] = {q.x0, q.x0 + 1, q.x0, q.x0 + 1};
        const int ny[4] = {q.y0, q.y0, q.y0 + 1, q.y0 + 1};
        const double w[4] = {(1 - q.fx) * (1 - q.fy), q.fx * (1 - q.fy), (1 - q.fx) * q.fy,
                             q.fx * q.fy};
        double du = 0, dv = 0;
        for (int c = 0; c < x.s.c; ++c) {
          const double g = dy.at(n, c, py, px);
          const double x00 = x.get0(n, c, q.y0, q.x0), x10 = x.get0(n, c, q.y0, q.x0 + 1);
          const double x01 = x.get0(n, c, q.y0 + 1, q.x0), x11 = x.get0(n, c, q.y0 + 1, q.x0 + 1);
          du += g * ((1 - q.fy) * (x10 - x00) + q.fy * (x11 - x01));
          dv += g * ((1 - q.fx) * (x01 - x00) + q.fx * (x11 - x10));
          if (dx)
            for (int k = 0; k < 4; ++k)
              if (nx[k] >= 0 && nx[k] < x.s.w && ny[k] >= 0 && ny[k] < x.s.h)
                dx->at(n, c, ny[k], nx[k]) += g * w[k];
        }
        if (dflow) {
          dflow->at(n, 0, py, px) = du;
          dflow->at(n, 1, py, px) = dv;
        }
      }
}

}  // namespace occ::ref

#include "reference/loss_ref.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace occ::ref {
namespace {

double sgn(double x) {
  return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
}

// Bilinear sample of channel c of sample n at (qx, qy), zero padding (SPEC §1).
double bilinear(const RefTensor& t, int n, int c, double qx, double qy) {
  double x0 = std::floor(qx), y0 = std::floor(qy);
  double fx = qx - x0, fy = qy - y0;
  int ix = int(x0), iy = int(y0);
  return (1 - fx) * (1 - fy) * t.get0(n, c, iy, ix) + fx * (1 - fy) * t.get0(n, c, iy, ix + 1) +
         (1 - fx) * fy * t.get0(n, c, iy + 1, ix) + fx * fy * t.get0(n, c, iy + 1, ix + 1);
}

double census_t(double d) {
  return d / std::sqrt(0.81 + d * d);
}
double census_t_grad(double d) {
  return 0.81 / std::pow(0.81 + d * d, 1.5);
}
double soft_hamming(double u) {
  return u * u / (0.1 + u * u);
}
double soft_hamming_grad(double u) {
  return 0.2 * u / ((0.1 + u * u) * (0.1 + u * u));
}
const double kGrey[3] = {0.2989, 0.5870, 0.1140};

}  // namespace

double psi(double x) {
  return std::pow(std::abs(x) + 0.01, 0.4);
}
double psi_grad(double x) {
  return sgn(x) * 0.4 * std::pow(std::abs(x) + 0.01, -0.6);
}

OcclusionRef occlusion_masks(const RefTensor& flow, double alpha1, double alpha2) {
  const Shape s = flow.s;
  const int half = s.n / 2;
  Shape ms{s.n, 1, s.h, s.w};
  OcclusionRef r{RefTensor(ms), RefTensor(ms), RefTensor(ms), RefTensor(ms), RefTensor(ms)};
  for (int n = 0; n < s.n; ++n) {
    int partner = n < half ? n + half : n - half;
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x) {
        double u = flow.at(n, 0, y, x), v = flow.at(n, 1, y, x);
        double qx = x + u, qy = y + v;
        double bu = bilinear(flow, partner, 0, qx, qy), bv = bilinear(flow, partner, 1, qx, qy);
        double lhs = std::hypot(u + bu, v + bv);
        double rhs = alpha1 * (std::hypot(u, v) + std::hypot(bu, bv)) + alpha2;
        double occ = lhs > rhs ? 1.0 : 0.0;
        double margin = std::min({qx, (s.w - 1) - qx, qy, (s.h - 1) - qy});
        r.occ.at(n, 0, y, x) = occ;
        r.occ_in_frame.at(n, 0, y, x) = margin >= 0 ? occ : 0.0;
        r.lhs.at(n, 0, y, x) = lhs;
        r.rhs.at(n, 0, y, x) = rhs;
        r.frame_margin.at(n, 0, y, x) = margin;
      }
  }
  return r;
}

double WeightsRef::at(int n, int y, int x) const {
  double w = 1.0;
  if (a) w = complement_a ? 1.0 - a->at(n, 0, y, x) : a->at(n, 0, y, x);
  if (b) w *= b->at(n, 0, y, x);
  return w;
}

double psi_loss(const RefTensor& a, const RefTensor& b, const WeightsRef& w, int half_batch,
                double gout, RefTensor* grad_a, RefTensor* grad_b, TermSums* sums) {
  const Shape s = a.s;
  if (grad_a) *grad_a = RefTensor(s);
  if (grad_b) *grad_b = RefTensor(s);
  double loss = 0;
  for (int dir = 0; dir < 2; ++dir) {
    double num = 0, den = 0;
    for (int n = dir * half_batch; n < (dir + 1) * half_batch; ++n)
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          double e = 0;
          for (int c = 0; c < s.c; ++c) e += psi(a.at(n, c, y, x) - b.at(n, c, y, x));
          num += w.at(n, y, x) * e / s.c;
          den += w.at(n, y, x);
        }
    if (sums) {
      sums->num[dir] = num;
      sums->den[dir] = den;
    }
    den += 1e-6;
    loss += num / den;
    for (int n = dir * half_batch; n < (dir + 1) * half_batch; ++n)
      for (int c = 0; c < s.c; ++c)
        for (int y = 0; y < s.h; ++y)
          for (int x = 0; x < s.w; ++x) {
            double g =
                gout * w.at(n, y, x) / (den * s.c) * psi_grad(a.at(n, c, y, x) - b.at(n, c, y, x));
            if (grad_a) grad_a->at(n, c, y, x) = g;
            if (grad_b) grad_b->at(n, c, y, x) = -g;
          }
  }
  return loss;
}

double census_grey(const RefTensor& img, int n, int y, int x) {
  if (x < 0 || y < 0 || x >= img.s.w || y >= img.s.h) return 0.0;
  return 255.0 * (kGrey[0] * img.at(n, 0, y, x) + kGrey[1] * img.at(n, 1, y, x) +
                  kGrey[2] * img.at(n, 2, y, x));
}

double census_distance(const RefTensor& a, const RefTensor& b, int n, int y, int x) {
  double ga = census_grey(a, n, y, x), gb = census_grey(b, n, y, x), dist = 0;
  for (int oy = -3; oy <= 3; ++oy)
    for (int ox = -3; ox <= 3; ++ox) {
      double u = census_t(census_grey(a, n, y + oy, x + ox) - ga) -
                 census_t(census_grey(b, n, y + oy, x + ox) - gb);
      dist += soft_hamming(u);
    }
  return dist;
}

double census_loss(const RefTensor& a, const RefTensor& b, const WeightsRef& w, int half_batch,
                   double gout, RefTensor* grad_a, RefTensor* grad_b, TermSums* sums) {
  const Shape s = a.s;
  auto border = [&](int y, int x) {
    return (x >= 3 && y >= 3 && x + 3 < s.w && y + 3 < s.h) ? 1.0 : 0.0;
  };
  // Gradients by the grey images first, then through grey into RGB.
  Shape gs{s.n, 1, s.h, s.w};
  RefTensor dga(gs), dgb(gs);
  double loss = 0;
  for (int dir = 0; dir < 2; ++dir) {
    double num = 0, den = 0;
    for (int n = dir * half_batch; n < (dir + 1) * half_batch; ++n)
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          double wt = w.at(n, y, x) * border(y, x);
          num += wt * psi(census_distance(a, b, n, y, x));
          den += wt;
        }
    if (sums) {
      sums->num[dir] = num;
      sums->den[dir] = den;
    }
    den += 1e-6;
    loss += num / den;
    // Backward: scatter from every pixel p into the greys its window reads.
    for (int n = dir * half_batch; n < (dir + 1) * half_batch; ++n)
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          double wt = w.at(n, y, x) * border(y, x);
          double k = gout * wt / den * psi_grad(census_distance(a, b, n, y, x));
          double ga = census_grey(a, n, y, x), gb = census_grey(b, n, y, x);
          for (int oy = -3; oy <= 3; ++oy)
            for (int ox = -3; ox <= 3; ++ox) {
              double da = census_grey(a, n, y + oy, x + ox) - ga;
              double db = census_grey(b, n, y + oy, x + ox) - gb;
              double h = k * soft_hamming_grad(census_t(da) - census_t(db));
              double ka = h * census_t_grad(da), kb = -h * census_t_grad(db);
              int qx = x + ox, qy = y + oy;
              if (qx >= 0 && qy >= 0 && qx < s.w && qy < s.h) {
                dga.at(n, 0, qy, qx) += ka;
                dgb.at(n, 0, qy, qx) += kb;
              }
              dga.at(n, 0, y, x) -= ka;
              dgb.at(n, 0, y, x) -= kb;
            }
        }
  }
  if (grad_a) *grad_a = RefTensor(s);
  if (grad_b) *grad_b = RefTensor(s);
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < s.h; ++y)
        for (int x = 0; x < s.w; ++x) {
          if (grad_a) grad_a->at(n, c, y, x) = 255.0 * kGrey[c] * dga.at(n, 0, y, x);
          if (grad_b) grad_b->at(n, c, y, x) = 255.0 * kGrey[c] * dgb.at(n, 0, y, x);
        }
  return loss;
}

double smoothness_loss(const RefTensor& flow, int half_batch, double gout, RefTensor* grad,
                       const RefTensor* image, double edge) {
  const Shape s = flow.s;
  if (edge != 0 && !(image && image->s == Shape{s.n, 3, s.h, s.w}))
    throw std::invalid_argument("ref::smoothness_loss: edge weighting needs a 2N x 3 image");
  // exp(-edge * mean_c |I(q) - I(p)|) of sample n, q = (y2, x2), p = (y, x); 1 unweighted.
  auto weight = [&](int n, int y, int x, int y2, int x2) {
    if (edge == 0) return 1.0;
    double d = 0;
    for (int c = 0; c < 3; ++c) d += std::abs(image->at(n, c, y2, x2) - image->at(n, c, y, x));
    return std::exp(-edge * d / 3.0);
  };
  double cx = double(half_batch) * s.c * s.h * (s.w - 1);
  double cy = double(half_batch) * s.c * (s.h - 1) * s.w;
  double ix = cx > 0 ? 1.0 / cx : 0.0, iy = cy > 0 ? 1.0 / cy : 0.0;
  if (grad) *grad = RefTensor(s);
  double loss = 0;
  for (int dir = 0; dir < 2; ++dir) {
    double sx = 0, sy = 0;
    for (int n = dir * half_batch; n < (dir + 1) * half_batch; ++n)
      for (int c = 0; c < s.c; ++c)
        for (int y = 0; y < s.h; ++y)
          for (int x = 0; x < s.w; ++x) {
            double v = flow.at(n, c, y, x);
            if (x + 1 < s.w) {
              double d = flow.at(n, c, y, x + 1) - v, w = weight(n, y, x, y, x + 1);
              sx += w * std::abs(d);
              if (grad) {
                grad->at(n, c, y, x + 1) += gout * ix * w * sgn(d);
                grad->at(n, c, y, x) -= gout * ix * w * sgn(d);
              }
            }
            if (y + 1 < s.h) {
              double d = flow.at(n, c, y + 1, x) - v, w = weight(n, y, x, y + 1, x);
              sy += w * std::abs(d);
              if (grad) {
                grad->at(n, c, y + 1, x) += gout * iy * w * sgn(d);
                grad->at(n, c, y, x) -= gout * iy * w * sgn(d);
              }
            }
          }
    loss += sx * ix + sy * iy;
  }
  return loss;
}

RefTensor mask_out(const RefTensor& x, const RefTensor& mask) {
  RefTensor y(x.s);
  for (int n = 0; n < x.s.n; ++n)
    for (int c = 0; c < x.s.c; ++c)
      for (int yy = 0; yy < x.s.h; ++yy)
        for (int xx = 0; xx < x.s.w; ++xx)
          y.at(n, c, yy, xx) = x.at(n, c, yy, xx) * (1.0 - mask.at(n, 0, yy, xx));
  return y;
}

}  // namespace occ::ref

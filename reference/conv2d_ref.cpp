#include "reference/conv2d_ref.h"

namespace occ::ref {

RefTensor conv2d_forward(const RefTensor& x, const RefTensor& w, const RefTensor& b,
                         const ConvSpec& p) {
  const int cout = w.s.n, cin = w.s.c, k = p.k, pad = p.pad();
  RefTensor y(Shape{x.s.n, cout, p.out_size(x.s.h), p.out_size(x.s.w)});
  // The plain sum over (ci, ky, kx) in that order; taps in the zero padding are skipped
  // (they add exactly 0), which leaves every result bit-identical and the loop cheap
  // enough for the whole-model reference (reference/model_ref.cpp).
  for (int n = 0; n < y.s.n; ++n)
    for (int co = 0; co < cout; ++co)
      for (int oy = 0; oy < y.s.h; ++oy)
        for (int ox = 0; ox < y.s.w; ++ox) {
          double s = b.d[co];
          for (int ci = 0; ci < cin; ++ci)
            for (int ky = 0; ky < k; ++ky) {
              const int iy = oy * p.stride + ky * p.dilation - pad;
              if (iy < 0 || iy >= x.s.h) continue;
              const double* xrow = &x.d[x.idx(n, ci, iy, 0)];
              const double* wrow = &w.d[w.idx(co, ci, ky, 0)];
              for (int kx = 0; kx < k; ++kx) {
                const int ix = ox * p.stride + kx * p.dilation - pad;
                if (ix >= 0 && ix < x.s.w) s += wrow[kx] * xrow[ix];
              }
            }
          y.at(n, co, oy, ox) = p.lrelu && s <= 0 ? 0.1 * s : s;
        }
  return y;
}

RefTensor conv2d_pre_activation_grad(const RefTensor& dy, const RefTensor& y, const ConvSpec& p) {
  RefTensor g = dy;
  if (p.lrelu)
    for (size_t i = 0; i < g.d.size(); ++i) g.d[i] *= y.d[i] > 0 ? 1.0 : 0.1;
  return g;
}

RefTensor conv2d_grad_input(const RefTensor& dy, const RefTensor& y, const RefTensor& w,
                            Shape x_shape, const ConvSpec& p) {
  RefTensor g = conv2d_pre_activation_grad(dy, y, p);
  RefTensor dx(x_shape);
  const int cout = w.s.n, cin = w.s.c, k = p.k, pad = p.pad();
  for (int n = 0; n < g.s.n; ++n)
    for (int co = 0; co < cout; ++co)
      for (int oy = 0; oy < g.s.h; ++oy)
        for (int ox = 0; ox < g.s.w; ++ox) {
          double gv = g.at(n, co, oy, ox);
          for (int ci = 0; ci < cin; ++ci)
            for (int ky = 0; ky < k; ++ky)
              for (int kx = 0; kx < k; ++kx) {
                int iy = oy * p.stride + ky * p.dilation - pad;
                int ix = ox * p.stride + kx * p.dilation - pad;
                if (iy < 0 || ix < 0 || iy >= x_shape.h || ix >= x_shape.w) continue;
                dx.at(n, ci, iy, ix) += gv * w.at(co, ci, ky, kx);
              }
        }
  return dx;
}

void conv2d_grad_weight(const RefTensor& dy, const RefTensor& y, const RefTensor& x,
                        const ConvSpec& p, RefTensor& dw, RefTensor& db) {
  RefTensor g = conv2d_pre_activation_grad(dy, y, p);
  const int cout = dy.s.c, cin = x.s.c, k = p.k, pad = p.pad();
  dw = RefTensor(Shape{cout, cin, k, k});
  db = RefTensor(Shape{1, cout, 1, 1});
  for (int n = 0; n < g.s.n; ++n)
    for (int co = 0; co < cout; ++co)
      for (int oy = 0; oy < g.s.h; ++oy)
        for (int ox = 0; ox < g.s.w; ++ox) {
          double gv = g.at(n, co, oy, ox);
          db.d[co] += gv;
          for (int ci = 0; ci < cin; ++ci)
            for (int ky = 0; ky < k; ++ky)
              for (int kx = 0; kx < k; ++kx)
                dw.at(co, ci, ky, kx) += gv * x.get0(n, ci, oy * p.stride + ky * p.dilation - pad,
                                                     ox * p.stride + kx * p.dilation - pad);
        }
}

}  // namespace occ::ref

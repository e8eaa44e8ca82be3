#include "reference/pool_ref.h"

namespace occ::ref {

RefTensor avgpool2x2(const RefTensor& x) {
  RefTensor y(Shape{x.s.n, x.s.c, x.s.h / 2, x.s.w / 2});
  for (int n = 0; n < y.s.n; ++n)
    for (int c = 0; c < y.s.c; ++c)
      for (int i = 0; i < y.s.h; ++i)
        for (int j = 0; j < y.s.w; ++j)
          y.at(n, c, i, j) =
              0.25 * (x.at(n, c, 2 * i, 2 * j) + x.at(n, c, 2 * i, 2 * j + 1) +
                      x.at(n, c, 2 * i + 1, 2 * j) + x.at(n, c, 2 * i + 1, 2 * j + 1));
  return y;
}

RefTensor avgpool2x2_backward(const RefTensor& dy, Shape in) {
  RefTensor dx(in);
  for (int n = 0; n < dy.s.n; ++n)
    for (int c = 0; c < dy.s.c; ++c)
      for (int i = 0; i < dy.s.h; ++i)
        for (int j = 0; j < dy.s.w; ++j)
          for (int a = 0; a < 2; ++a)
            for (int b = 0; b < 2; ++b)
              dx.at(n, c, 2 * i + a, 2 * j + b) += 0.25 * dy.at(n, c, i, j);
  return dx;
}

}  // namespace occ::ref

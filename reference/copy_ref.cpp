#include "reference/copy_ref.h"

#include <algorithm>

namespace occ::ref {

RefTensor window(const RefTensor& x, Shape out, int y0, int x0) {
  RefTensor y(out);
  for (int n = 0; n < out.n; ++n)
    for (int c = 0; c < out.c; ++c)
      for (int i = 0; i < out.h; ++i)
        for (int j = 0; j < out.w; ++j)
          y.at(n, c, i, j) =
              x.at(n, c, std::clamp(i + y0, 0, x.s.h - 1), std::clamp(j + x0, 0, x.s.w - 1));
  return y;
}

RefTensor window_backward(const RefTensor& dy, Shape in, int y0, int x0) {
  RefTensor dx(in);
  for (int n = 0; n < dy.s.n; ++n)
    for (int c = 0; c < dy.s.c; ++c)
      for (int i = 0; i < dy.s.h; ++i)
        for (int j = 0; j < dy.s.w; ++j)
          dx.at(n, c, std::clamp(i + y0, 0, in.h - 1), std::clamp(j + x0, 0, in.w - 1)) +=
              dy.at(n, c, i, j);
  return dx;
}

}  // namespace occ::ref

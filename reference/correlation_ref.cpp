#include "reference/correlation_ref.h"

namespace occ::ref {

RefTensor correlation_forward(const RefTensor& fa, const RefTensor& fb, int radius, bool lrelu) {
  const Shape& s = fa.s;
  const int d = 2 * radius + 1;
  RefTensor y({s.n, d * d, s.h, s.w});
  for (int n = 0; n < s.n; ++n)
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx) {
        const int j = (dy + radius) * d + (dx + radius);
        for (int py = 0; py < s.h; ++py)
          for (int px = 0; px < s.w; ++px) {
            double acc = 0;
            const int qy = py + dy, qx = px + dx;
            if (qy >= 0 && qy < s.h && qx >= 0 && qx < s.w)
              for (int c = 0; c < s.c; ++c) acc += fa.at(n, c, py, px) * fb.at(n, c, qy, qx);
            acc /= s.c;
            if (lrelu && acc <= 0) acc *= 0.1;
            y.at(n, j, py, px) = acc;
          }
      }
  return y;
}

void correlation_backward(const RefTensor& dy, const RefTensor& y, const RefTensor& fa,
                          const RefTensor& fb, int radius, bool lrelu, RefTensor* dfa,
                          RefTensor* dfb) {
  const Shape& s = fa.s;
  const int d = 2 * radius + 1;
  if (dfa) *dfa = RefTensor(s);
  if (dfb) *dfb = RefTensor(s);
  for (int n = 0; n < s.n; ++n)
    for (int oy = -radius; oy <= radius; ++oy)
      for (int ox = -radius; ox <= radius; ++ox) {
        const int j = (oy + radius) * d + (ox + radius);
        for (int py = 0; py < s.h; ++py)
          for (int px = 0; px < s.w; ++px) {
            const int qy = py + oy, qx = px + ox;
            if (qy < 0 || qy >= s.h || qx < 0 || qx >= s.w) continue;
            double g = dy.at(n, j, py, px) / s.c;
            if (lrelu && !(y.at(n, j, py, px) > 0)) g *= 0.1;
            for (int c = 0; c < s.c; ++c) {
              if (dfa) dfa->at(n, c, py, px) += g * fb.at(n, c, qy, qx);
              if (dfb) dfb->at(n, c, qy, qx) += g * fa.at(n, c, py, px);
            }
          }
      }
}

}  // namespace occ::ref

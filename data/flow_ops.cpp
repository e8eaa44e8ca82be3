#include "data/flow_ops.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ::data {

float sample_bilinear(const float* X, int w, int h, float qx, float qy) {
  if (!(qx > -1.f && qx < float(w) && qy > -1.f && qy < float(h))) return 0.f;  // also NaN
  const float fx0 = std::floor(qx), fy0 = std::floor(qy);
  const int x0 = int(fx0), y0 = int(fy0);
  const float ax = qx - fx0, ay = qy - fy0;
  auto at = [&](int x, int y) {
    return (x >= 0 && x < w && y >= 0 && y < h) ? X[size_t(y) * w + x] : 0.f;
  };
  return (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) +
         ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
}

Image warp_image(const Image& img, const FlowField& f) {
  Image out(f.w, f.h);
  for (int c = 0; c < 3; ++c) {
    const float* src = img.plane(c);
    float* dst = out.plane(c);
    for (int y = 0; y < f.h; ++y)
      for (int x = 0; x < f.w; ++x) {
        size_t i = size_t(y) * f.w + x;
        dst[i] = sample_bilinear(src, img.w, img.h, float(x) + f.u()[i], float(y) + f.v()[i]);
      }
  }
  return out;
}

Mask in_frame_mask(const FlowField& f) {
  Mask m(f.w, f.h);
  for (int y = 0; y < f.h; ++y)
    for (int x = 0; x < f.w; ++x) {
      size_t i = size_t(y) * f.w + x;
      float qx = float(x) + f.u()[i], qy = float(y) + f.v()[i];
      m.data[i] = (qx >= 0.f && qx <= float(f.w - 1) && qy >= 0.f && qy <= float(f.h - 1)) ? 1 : 0;
    }
  return m;
}

std::vector<float> grey255(const Image& img) {
  std::vector<float> g(size_t(img.w) * img.h);
  const float *r = img.plane(0), *gr = img.plane(1), *b = img.plane(2);
  for (size_t i = 0; i < g.size(); ++i)
    g[i] = 255.f * (0.2989f * r[i] + 0.5870f * gr[i] + 0.1140f * b[i]);
  return g;
}

double grey_mae(const Image& a, const Image& b, const Mask& weight) {
  auto ga = grey255(a), gb = grey255(b);
  double s = 0;
  size_t n = 0;
  for (size_t i = 0; i < ga.size(); ++i)
    if (weight.data[i]) {
      s += std::fabs(double(ga[i]) - gb[i]);
      ++n;
    }
  return n ? s / double(n) : std::numeric_limits<double>::quiet_NaN();
}

namespace {
template <class T>
void flip_plane(T* p, int w, int h, bool horizontal) {
  if (horizontal) {
    for (int y = 0; y < h; ++y) std::reverse(p + size_t(y) * w, p + size_t(y + 1) * w);
  } else {
    for (int y = 0; y < h / 2; ++y)
      std::swap_ranges(p + size_t(y) * w, p + size_t(y + 1) * w, p + size_t(h - 1 - y) * w);
  }
}
}  // namespace

void flip_image(Image& img, bool horizontal) {
  for (int c = 0; c < 3; ++c) flip_plane(img.plane(c), img.w, img.h, horizontal);
}

void flip_flow(FlowField& f, bool horizontal) {
  flip_plane(f.u(), f.w, f.h, horizontal);
  flip_plane(f.v(), f.w, f.h, horizontal);
  flip_plane(f.valid.data(), f.w, f.h, horizontal);
  float* comp = horizontal ? f.u() : f.v();
  for (size_t i = 0; i < size_t(f.w) * f.h; ++i) comp[i] = -comp[i];
}

void flip_mask(Mask& m, bool horizontal) {
  flip_plane(m.data.data(), m.w, m.h, horizontal);
}

}  // namespace occ::data

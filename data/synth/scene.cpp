#include "data/synth/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ::data::synth {

void Shape::finalize() {
  if (kind == kEllipse) {
    bx0 = -rx, bx1 = rx, by0 = -ry, by1 = ry;
  } else if (kind == kPolygon) {
    bx0 = *std::min_element(px.begin(), px.end());
    bx1 = *std::max_element(px.begin(), px.end());
    by0 = *std::min_element(py.begin(), py.end());
    by1 = *std::max_element(py.begin(), py.end());
  } else if (kind == kBlob) {
    double reach = 1;
    for (double a : px) reach += std::fabs(a);
    bx0 = by0 = -rx * reach;
    bx1 = by1 = rx * reach;
  } else if (kind == kFrame) {
    const double pad = std::max(rx, ry);
    bx0 = *std::min_element(px.begin(), px.end()) - pad;
    bx1 = *std::max_element(px.begin(), px.end()) + pad;
    by0 = *std::min_element(py.begin(), py.end()) - pad;
    by1 = *std::max_element(py.begin(), py.end()) + pad;
  }
}

bool Shape::contains(double x, double y) const {
  if (kind == kPlane) return true;
  if (x < bx0 || x > bx1 || y < by0 || y > by1) return false;
  if (kind == kEllipse) {
    const double a = x / rx, b = y / ry;
    return a * a + b * b <= 1.0;
  }
  if (kind == kBlob) {
    // Star-shaped: radius rx (1 + sum_k px[k] cos((k + 2) theta + py[k])).
    const double t = std::atan2(y, x);
    double r = 1;
    for (size_t k = 0; k < px.size(); ++k) r += px[k] * std::cos(double(k + 2) * t + py[k]);
    return x * x + y * y <= rx * rx * r * r;
  }
  if (kind == kFrame) {
    // A union of bars (capsules): within the half-width of a segment.
    for (size_t k = 0; k + 1 < px.size(); k += 2) {
      const double ax = px[k], ay = py[k], dx = px[k + 1] - ax, dy = py[k + 1] - ay;
      const double len2 = dx * dx + dy * dy;
      const double t = len2 > 0 ? std::clamp(((x - ax) * dx + (y - ay) * dy) / len2, 0.0, 1.0) : 0;
      const double ex = x - ax - t * dx, ey = y - ay - t * dy, hw = k == 0 ? ry : rx;
      if (ex * ex + ey * ey <= hw * hw) return true;
    }
    return false;
  }
  // Crossing-number test.
  bool in = false;
  const size_t n = px.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++)
    if ((py[i] > y) != (py[j] > y) && x < (px[j] - px[i]) * (y - py[i]) / (py[j] - py[i]) + px[i])
      in = !in;
  return in;
}

void Photo::sample(double x, double y, float out[3]) const {
  // Mirror into [0, w - 1] x [0, h - 1] (period 2 (n - 1)), then bilinear.
  auto mirror = [](double v, int n) {
    if (n == 1) return 0.0;
    const double period = 2.0 * (n - 1);
    v = std::fmod(std::fabs(v), period);
    return v > n - 1 ? period - v : v;
  };
  x = mirror(x, w);
  y = mirror(y, h);
  const int x0 = std::min(int(x), w - 1), y0 = std::min(int(y), h - 1);
  const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
  const float fx = float(x - x0), fy = float(y - y0);
  const uint8_t* p00 = &rgb[(size_t(y0) * w + x0) * 3];
  const uint8_t* p01 = &rgb[(size_t(y0) * w + x1) * 3];
  const uint8_t* p10 = &rgb[(size_t(y1) * w + x0) * 3];
  const uint8_t* p11 = &rgb[(size_t(y1) * w + x1) * 3];
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + fx * (p01[c] - p00[c]);
    const float bot = p10[c] + fx * (p11[c] - p10[c]);
    out[c] = (top + fy * (bot - top)) * (1.0f / 255.0f);
  }
}

void Warp::displace(double x, double y, double& dx, double& dy) const {
  dx = dy = 0;
  for (const Wave& w : waves) {
    const double s = std::sin(w.kx * x + w.ky * y + w.phase);
    dx += w.ax * s;
    dy += w.ay * s;
  }
}

void Warp::invert(double x, double y, double& px, double& py) const {
  // p = q - d(p) contracts (|Jacobian of d| < 1/2 by construction): 12 rounds leave an
  // error under 1e-3 of the displacement.
  px = x, py = y;
  for (int it = 0; it < 12; ++it) {
    double dx, dy;
    displace(px, py, dx, dy);
    px = x - dx;
    py = y - dy;
  }
}

void Layer::colour(double x, double y, float rgb[3]) const {
  if (photo) {
    double px, py;
    to_photo.apply(x, y, px, py);
    photo->sample(px, py, rgb);
  } else {
    texture.eval(x, y, rgb);
  }
}

namespace {

struct Prepared {
  Affine inv[2];  // frame k -> layer coordinates (before the warp for k = 1)
  Affine map[2];  // map[0]: frame 1 -> frame 2, map[1]: frame 2 -> frame 1 (no warp)
  bool warped = false;
};

class Placement {
 public:
  explicit Placement(const Scene& s) : s_(s), P_(s.layers.size()) {
    for (size_t l = 0; l < s.layers.size(); ++l) {
      const Layer& L = s.layers[l];
      P_[l].inv[0] = L.to_frame[0].inverse();
      P_[l].inv[1] = L.to_frame[1].inverse();
      P_[l].map[0] = L.to_frame[1] * P_[l].inv[0];
      P_[l].map[1] = L.to_frame[0] * P_[l].inv[1];
      P_[l].warped = !L.warp.waves.empty();
    }
  }
  // Frame k point -> layer l's coordinates.
  void to_layer(int l, int k, double x, double y, double& lx, double& ly) const {
    P_[l].inv[k].apply(x, y, lx, ly);
    if (k == 1 && P_[l].warped) s_.layers[l].warp.invert(lx, ly, lx, ly);
  }
  // Frame k point on layer l -> its position in the other frame.
  void to_other(int l, int k, double x, double y, double& ox, double& oy) const {
    if (!P_[l].warped) return P_[l].map[k].apply(x, y, ox, oy);
    double lx, ly;
    to_layer(l, k, x, y, lx, ly);
    if (k == 0) {
      double dx, dy;
      s_.layers[l].warp.displace(lx, ly, dx, dy);
      lx += dx;
      ly += dy;
    }
    s_.layers[l].to_frame[1 - k].apply(lx, ly, ox, oy);
  }
  // Index of the topmost layer covering frame point (x, y) in frame k.
  int top_layer(int k, double x, double y) const {
    for (int l = int(s_.layers.size()) - 1; l > 0; --l) {
      double lx, ly;
      to_layer(l, k, x, y, lx, ly);
      if (s_.layers[l].shape.contains(lx, ly)) return l;
    }
    return 0;
  }
  // Share of the pixel at frame point (x, y) that layer l covers, 3 x 3 samples placed
  // through the local affine part of the map (the warp's Jacobian is small).
  double coverage(int l, int k, double lx, double ly) const {
    if (l == 0) return 1.0;
    const Affine& A = P_[l].inv[k];
    int n = 0;
    for (int j = -1; j <= 1; ++j)
      for (int i = -1; i <= 1; ++i) {
        const double ox = i / 3.0, oy = j / 3.0;
        n += s_.layers[l].shape.contains(lx + A.a * ox + A.b * oy, ly + A.c * ox + A.d * oy);
      }
    return n / 9.0;
  }

 private:
  const Scene& s_;
  std::vector<Prepared> P_;
};

// Renders frame k and its flow / masks towards the other frame.
void render_frame(const Scene& s, const Placement& P, int k, Image& img, FlowField& flow, Mask& occ,
                  Mask& oof) {
  const int w = s.w, h = s.h;
  img = Image(w, h);
  flow = FlowField(w, h);
  occ = Mask(w, h);
  oof = Mask(w, h);
  const int n_layers = int(s.layers.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const int l = P.top_layer(k, x, y);
      float rgb[3];
      if (s.antialias) {
        float acc[3] = {0, 0, 0};
        for (int m = 0; m < n_layers; ++m) {
          double mx, my;
          P.to_layer(m, k, x, y, mx, my);
          const float a = float(P.coverage(m, k, mx, my));
          if (a == 0) continue;
          float c[3];
          s.layers[m].colour(mx, my, c);
          for (int ch = 0; ch < 3; ++ch) acc[ch] = acc[ch] * (1 - a) + c[ch] * a;
        }
        for (int ch = 0; ch < 3; ++ch) rgb[ch] = acc[ch];
      } else {
        double lx, ly;
        P.to_layer(l, k, x, y, lx, ly);
        s.layers[l].colour(lx, ly, rgb);
      }
      for (int c = 0; c < 3; ++c) img.plane(c)[i] = rgb[c];
      double qx, qy;
      P.to_other(l, k, x, y, qx, qy);
      flow.u()[i] = float(qx - x);
      flow.v()[i] = float(qy - y);
      // The same closed interval as SPEC §3's in-frame test.
      const bool out = !(qx >= 0 && qx <= w - 1 && qy >= 0 && qy <= h - 1);
      oof.data[i] = out;
      // The layer's point is at q in the other frame; anything on top of it there hides it.
      occ.data[i] = out || P.top_layer(1 - k, qx, qy) != l;
    }
}

}  // namespace

Rendered render(const Scene& s) {
  const Placement P(s);
  Rendered r;
  render_frame(s, P, 0, r.img1, r.flow, r.occ, r.oof);
  render_frame(s, P, 1, r.img2, r.flow_b, r.occ_b, r.oof_b);
  return r;
}

}  // namespace occ::data::synth

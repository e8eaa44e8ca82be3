#include "data/synth/scene.h"

#include <algorithm>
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
  }
}

bool Shape::contains(double x, double y) const {
  if (kind == kPlane) return true;
  if (x < bx0 || x > bx1 || y < by0 || y > by1) return false;
  if (kind == kEllipse) {
    const double a = x / rx, b = y / ry;
    return a * a + b * b <= 1.0;
  }
  // Crossing-number test.
  bool in = false;
  const size_t n = px.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++)
    if ((py[i] > y) != (py[j] > y) && x < (px[j] - px[i]) * (y - py[i]) / (py[j] - py[i]) + px[i])
      in = !in;
  return in;
}

namespace {

struct Prepared {
  Affine inv[2];  // frame k -> layer coordinates
  Affine map[2];  // map[0]: frame 1 -> frame 2, map[1]: frame 2 -> frame 1
};

// Index of the topmost layer covering frame point (x, y) in frame k.
int top_layer(const Scene& s, const std::vector<Prepared>& P, int k, double x, double y) {
  for (int l = int(s.layers.size()) - 1; l > 0; --l) {
    double lx, ly;
    P[l].inv[k].apply(x, y, lx, ly);
    if (s.layers[l].shape.contains(lx, ly)) return l;
  }
  return 0;
}

// Renders frame k and its flow / masks towards the other frame.
void render_frame(const Scene& s, const std::vector<Prepared>& P, int k, Image& img,
                  FlowField& flow, Mask& occ, Mask& oof) {
  const int w = s.w, h = s.h;
  img = Image(w, h);
  flow = FlowField(w, h);
  occ = Mask(w, h);
  oof = Mask(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const int l = top_layer(s, P, k, x, y);
      double lx, ly, qx, qy;
      P[l].inv[k].apply(x, y, lx, ly);
      float rgb[3];
      s.layers[l].texture.eval(lx, ly, rgb);
      for (int c = 0; c < 3; ++c) img.plane(c)[i] = rgb[c];
      P[l].map[k].apply(x, y, qx, qy);
      flow.u()[i] = float(qx - x);
      flow.v()[i] = float(qy - y);
      // The same closed interval as SPEC §3's in-frame test.
      const bool out = !(qx >= 0 && qx <= w - 1 && qy >= 0 && qy <= h - 1);
      oof.data[i] = out;
      // The layer's point is at q in the other frame; anything on top of it there hides it.
      occ.data[i] = out || top_layer(s, P, 1 - k, qx, qy) != l;
    }
}

}  // namespace

Rendered render(const Scene& s) {
  std::vector<Prepared> P(s.layers.size());
  for (size_t l = 0; l < s.layers.size(); ++l) {
    const Layer& L = s.layers[l];
    P[l].inv[0] = L.to_frame[0].inverse();
    P[l].inv[1] = L.to_frame[1].inverse();
    P[l].map[0] = L.to_frame[1] * P[l].inv[0];
    P[l].map[1] = L.to_frame[0] * P[l].inv[1];
  }
  Rendered r;
  render_frame(s, P, 0, r.img1, r.flow, r.occ, r.oof);
  render_frame(s, P, 1, r.img2, r.flow_b, r.occ_b, r.oof_b);
  return r;
}

}  // namespace occ::data::synth

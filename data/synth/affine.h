#pragma once
// 2-D affine maps p' = M p + t, used for every layer's placement and motion.
#include <cmath>

namespace occ::data::synth {

struct Affine {
  double a = 1, b = 0, c = 0, d = 1, tx = 0, ty = 0;  // [a b; c d] p + t

  void apply(double x, double y, double& ox, double& oy) const {
    ox = a * x + b * y + tx;
    oy = c * x + d * y + ty;
  }
  Affine inverse() const {
    const double det = a * d - b * c;
    Affine r{d / det, -b / det, -c / det, a / det, 0, 0};
    r.tx = -(r.a * tx + r.b * ty);
    r.ty = -(r.c * tx + r.d * ty);
    return r;
  }
  // (this o o)(p) = this(o(p))
  Affine operator*(const Affine& o) const {
    return {a * o.a + b * o.c, a * o.b + b * o.d,        c * o.a + d * o.c,
            c * o.b + d * o.d, a * o.tx + b * o.ty + tx, c * o.tx + d * o.ty + ty};
  }
  static Affine translate(double x, double y) { return {1, 0, 0, 1, x, y}; }
  // Rotation by angle (radians) and uniform scale s about the point (cx, cy).
  static Affine rotate_scale(double angle, double s, double cx, double cy) {
    const double co = std::cos(angle) * s, si = std::sin(angle) * s;
    Affine r{co, -si, si, co, 0, 0};
    r.tx = cx - (co * cx - si * cy);
    r.ty = cy - (si * cx + co * cy);
    return r;
  }
};

}  // namespace occ::data::synth

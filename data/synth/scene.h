#pragma once
// A layered scene: layer 0 is the background (covers the whole plane), later layers are
// drawn on top. Each layer has a shape and a texture in its own coordinates and two
// placements: to_frame[0] maps layer coordinates into frame 1, to_frame[1] into frame 2.
// Because both frames are rendered by inverse mapping from those placements, the flow
// and the occlusions are exact: for a pixel p of frame 1 on top layer L, the flow is
// to_frame[1](to_frame[0]^-1(p)) - p.
#include <vector>

#include "data/synth/affine.h"
#include "data/synth/texture.h"
#include "data/types.h"

namespace occ::data::synth {

struct Shape {
  enum Kind { kPlane, kEllipse, kPolygon } kind = kPlane;
  double rx = 0, ry = 0;                      // ellipse semi-axes (centred at the origin)
  std::vector<double> px, py;                 // polygon vertices
  double bx0 = 0, by0 = 0, bx1 = 0, by1 = 0;  // bounding box (computed by finalize)

  void finalize();
  bool contains(double x, double y) const;
};

struct Layer {
  Shape shape;
  Texture texture;
  Affine to_frame[2];
};

struct Scene {
  int w = 0, h = 0;
  std::vector<Layer> layers;  // [0] = background
};

// Frames, forward / backward flow and masks of one rendered scene.
struct Rendered {
  Image img1, img2;
  FlowField flow, flow_b;  // all pixels valid
  Mask occ, occ_b;         // no correspondence in the other frame (hidden or out of frame)
  Mask oof, oof_b;         // the out-of-frame part of occ / occ_b
};

Rendered render(const Scene& scene);

}  // namespace occ::data::synth

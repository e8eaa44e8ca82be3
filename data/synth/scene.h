#pragma once
// A layered scene: layer 0 is the background (covers the whole plane), later layers are
// drawn on top. Each layer has a shape and a texture in its own coordinates and two
// placements: to_frame[0] maps layer coordinates into frame 1, to_frame[1] into frame 2.
// Because both frames are rendered by inverse mapping from those placements, the flow
// and the occlusions are exact: for a pixel p of frame 1 on top layer L, the flow is
// to_frame[1](to_frame[0]^-1(p)) - p.
#include <cstdint>
#include <vector>

#include "data/synth/affine.h"
#include "data/synth/texture.h"
#include "data/types.h"

namespace occ::data::synth {

struct Shape {
  enum Kind { kPlane, kEllipse, kPolygon, kBlob, kFrame } kind = kPlane;
  // ellipse semi-axes (centred at the origin); blob: rx = radius; frame: ry = the first
  // bar's half-width, rx = the other bars' half-width
  double rx = 0, ry = 0;
  // polygon vertices; blob: harmonic amplitudes and phases; frame: bar k runs from
  // (px[2k], py[2k]) to (px[2k + 1], py[2k + 1])
  std::vector<double> px, py;
  double bx0 = 0, by0 = 0, bx1 = 0, by1 = 0;  // bounding box (computed by finalize)

  void finalize();
  bool contains(double x, double y) const;
};

// An 8-bit RGB photograph (interleaved), the texture source of photo layers.
struct Photo {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  // Bilinear RGB in [0, 1] at photo pixel (x, y); mirrored past the edges.
  void sample(double x, double y, float out[3]) const;
};

// A smooth non-rigid displacement in layer coordinates, d(p) = sum of a few sine waves.
// Its Jacobian stays well under 1 (each wave's amplitude x wavenumber is bounded by the
// generator), so p + d(p) is invertible and a fixed-point iteration inverts it.
struct Warp {
  struct Wave {
    double kx = 0, ky = 0, phase = 0, ax = 0, ay = 0;
  };
  std::vector<Wave> waves;
  void displace(double x, double y, double& dx, double& dy) const;
  // Solves p + d(p) = (x, y) for p.
  void invert(double x, double y, double& px, double& py) const;
};

struct Layer {
  Shape shape;
  Texture texture;
  // When photo is set, the layer's colour is the photo at to_photo(p) instead of texture.
  const Photo* photo = nullptr;
  Affine to_photo;
  Affine to_frame[2];
  // Frame 2's placement is to_frame[1](p + warp(p)): the non-rigid part of its motion.
  Warp warp;
  void colour(double x, double y, float rgb[3]) const;
};

struct Scene {
  int w = 0, h = 0;
  std::vector<Layer> layers;  // [0] = background
  // Colours are composited back to front with each layer's coverage of the pixel (3 x 3
  // samples, anti-aliased edges); flow and masks follow the top layer at the pixel centre.
  bool antialias = false;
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

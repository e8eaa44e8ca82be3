#pragma once
// Procedural, band-limited colour textures defined in a layer's own coordinates, so a
// moving layer carries its texture with it exactly. Multi-scale value noise, a colour
// gradient and soft stripes (edges); the finest octave stays at ~5 px or more so bilinear
// warping of the rendered frame reconstructs it well.
#include <cstdint>

#include "base/rng.h"

namespace occ::data::synth {

struct Texture {
  float c0[3], c1[3], c2[3];  // base colours mixed by two noise fields
  double base_wavelength = 32;
  int octaves = 4;
  double persistence = 0.55;
  double grad[2] = {0, 0};  // colour gradient per pixel (on the c0 -> c2 axis)
  double stripe_k[2] = {0, 0}, stripe_phase = 0, stripe_amp = 0, stripe_sharp = 2;
  uint32_t seed = 0;

  // scale: the layer's size over the detail; stripes appear with probability
  // stripe_probability.
  static Texture random(Rng& rng, double scale, double stripe_probability = 0.5);
  // RGB in [0, 1] at layer coordinates (x, y).
  void eval(double x, double y, float rgb[3]) const;
};

}  // namespace occ::data::synth

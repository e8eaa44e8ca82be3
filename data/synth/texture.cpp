#include "data/synth/texture.h"

#include <algorithm>
#include <cmath>

namespace occ::data::synth {
namespace {

inline uint32_t hash2(int32_t x, int32_t y, uint32_t seed) {
  uint32_t h = uint32_t(x) * 0x8DA6B343u ^ uint32_t(y) * 0xD8163841u ^ seed * 0xCB1AB31Fu;
  h ^= h >> 16;
  h *= 0x7FEB352Du;
  h ^= h >> 15;
  h *= 0x846CA68Bu;
  h ^= h >> 16;
  return h;
}

// Value noise in [0, 1] with smoothstep interpolation between lattice values.
inline double value_noise(double x, double y, uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int32_t ix = int32_t(fx), iy = int32_t(fy);
  double tx = x - fx, ty = y - fy;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const double k = 1.0 / 4294967296.0;
  double v00 = hash2(ix, iy, seed) * k, v10 = hash2(ix + 1, iy, seed) * k;
  double v01 = hash2(ix, iy + 1, seed) * k, v11 = hash2(ix + 1, iy + 1, seed) * k;
  return (1 - ty) * ((1 - tx) * v00 + tx * v10) + ty * ((1 - tx) * v01 + tx * v11);
}

double fbm(double x, double y, const Texture& t, uint32_t salt) {
  double s = 0, amp = 1, norm = 0, wl = t.base_wavelength;
  for (int o = 0; o < t.octaves; ++o) {
    s += amp * value_noise(x / wl, y / wl, t.seed + salt * 7919u + uint32_t(o) * 104729u);
    norm += amp;
    amp *= t.persistence;
    wl *= 0.5;
  }
  return s / norm;
}

}  // namespace

Texture Texture::random(Rng& rng, double scale, double stripe_probability) {
  Texture t;
  for (int c = 0; c < 3; ++c) {
    t.c0[c] = float(rng.uniform(0.05, 0.95));
    t.c1[c] = float(rng.uniform(0.05, 0.95));
    t.c2[c] = float(rng.uniform(0.05, 0.95));
  }
  // Never below 6 px, so even small shapes' textures stay resolvable by bilinear warping.
  t.base_wavelength = std::max(6.0, scale * rng.uniform(0.15, 0.5));
  // Octaves down to a ~5 px wavelength: finer detail is not reproduced by bilinear
  // warping, so the ground truth would no longer explain the frames.
  t.octaves = std::clamp(int(std::log2(t.base_wavelength / 5.0)) + 1, 1, 6);
  t.persistence = rng.uniform(0.4, 0.7);
  double ga = rng.uniform(0, 2 * M_PI), gm = rng.uniform(0, 1.0) / scale;
  t.grad[0] = gm * std::cos(ga);
  t.grad[1] = gm * std::sin(ga);
  if (rng.bernoulli(stripe_probability)) {
    double sa = rng.uniform(0, 2 * M_PI), wl = rng.uniform(10, std::max(12.0, scale * 0.3));
    t.stripe_k[0] = 2 * M_PI / wl * std::cos(sa);
    t.stripe_k[1] = 2 * M_PI / wl * std::sin(sa);
    t.stripe_phase = rng.uniform(0, 2 * M_PI);
    t.stripe_amp = rng.uniform(0.1, 0.35);
    t.stripe_sharp = rng.uniform(1, 2);
  }
  t.seed = uint32_t(rng.next());
  return t;
}

void Texture::eval(double x, double y, float rgb[3]) const {
  const double n1 = fbm(x, y, *this, 1), n2 = fbm(x, y, *this, 2);
  double g = grad[0] * x + grad[1] * y;
  g = std::fabs(g - 2 * std::floor(g / 2) - 1);  // triangle wave: long ramps, no jumps
  double stripe = 0;
  if (stripe_amp > 0)
    stripe = stripe_amp *
             std::tanh(stripe_sharp * std::sin(stripe_k[0] * x + stripe_k[1] * y + stripe_phase));
  // Contrast-stretch the noise (fbm clusters around 0.5).
  const double m1 = std::clamp((n1 - 0.5) * 2.2 + 0.5, 0.0, 1.0);
  const double m2 = std::clamp((n2 - 0.5) * 1.8 + 0.5, 0.0, 1.0) * 0.6 + 0.25 * g;
  for (int c = 0; c < 3; ++c) {
    double v = c0[c] + (c1[c] - c0[c]) * m1;
    v += (c2[c] - v) * std::min(m2, 1.0) + stripe;
    rgb[c] = float(std::clamp(v, 0.0, 1.0));
  }
}

}  // namespace occ::data::synth

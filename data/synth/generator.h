#pragma once
// Random scenes for training and tests: a textured background under a global affine
// motion (so some pixels leave the frame) and several textured shapes, each with its own
// affine motion, in depth order. Deterministic: sample i of seed S depends on (S, i) only.
#include <cstdint>
#include <filesystem>
#include <string>

#include "data/synth/scene.h"

namespace occ::data::synth {

struct MotionRange {
  double translation = 4;  // max |t| per axis, pixels
  double rotation = 2;     // max |angle|, degrees
  double zoom = 0.02;      // max |scale - 1|
};

struct SynthConfig {
  int w = 128, h = 128;
  MotionRange background{4, 2, 0.02};
  MotionRange foreground{12, 8, 0.06};
  int min_shapes = 3, max_shapes = 6;
  double min_radius = 0.08, max_radius = 0.25;  // of min(w, h)
  double noise = 0;       // sd of Gaussian pixel noise added to both frames (0..1 units)
  double blur = 0;        // Gaussian blur sigma (pixels) applied to both frames
  double brightness = 0;  // frame 2 gain drawn from [1 - b, 1 + b]
  double detail = 1;      // texture wavelengths divided by this (finer, richer texture)
  // Share of textures with a soft stripe pattern: stripes move ambiguously along
  // themselves (the aperture problem), so a photometric loss cannot pin their flow down.
  double stripe_probability = 0.5;
  double val_fraction = 0.1;  // share of samples tagged 2 (validation) in the split list
};

Scene random_scene(const SynthConfig& cfg, uint64_t seed);
// Renders the scene for (seed, index) and applies blur, brightness and noise.
Rendered generate(const SynthConfig& cfg, uint64_t seed, uint64_t index);

// Writes samples 1..count in the Flying Chairs layout under dir (see docs/DATA.md):
// data/NNNNN_img1.ppm, _img2.ppm, _flow.flo, _flow_b.flo, _occ.png, _occ_b.png, _oof.png,
// plus FlyingChairs_train_val.txt and synth.json (the configuration and seed).
void write_synth_dataset(const std::filesystem::path& dir, int count, const SynthConfig& cfg,
                         uint64_t seed);

// The parts of that layout shared with the layered photo generator (layered.h): one
// sample's seven files, and the split list with validation samples spread evenly.
void write_rendered_sample(const std::filesystem::path& dir, int index, const Rendered& r);
void write_split_list(const std::filesystem::path& dir, int count, double val_fraction);
void blur_image(Image& img, double sigma);

}  // namespace occ::data::synth

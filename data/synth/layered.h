#pragma once
// Layered photo scenes in the manner of Flying Chairs and AutoFlow: a background and a few
// foreground layers, each cut from a real photograph by a random mask (ellipse, polygon,
// smooth blob or, as an option, a chair-like frame of thin bars), each moving by its own random
// motion (translation of log-uniform magnitude from a fraction of a pixel to tens of pixels,
// rotation, zoom, shear, and a smooth non-rigid part), composited back to front with anti-aliased
// edges, so layers occlude one another and content leaves the frame. Flow both ways and occlusion
// masks are exact (the non-rigid part is inverted to 1e-4 px). Frame 2 may change in brightness and
// contrast; both frames may be blurred and get noise. Deterministic: sample i of seed S depends
// only on (S, i) and the photo library.
#include <cstdint>
#include <filesystem>

#include "data/synth/photo_library.h"
#include "data/synth/scene.h"

namespace occ::data::synth {

struct LayerMotion {
  double translation = 0;  // max |t| (pixels); the magnitude is log-uniform from min_translation
  double rotation = 0;     // max |angle| (degrees)
  double zoom = 0;         // max |scale - 1|
  double shear = 0;        // max |shear|
  double nonrigid = 0;     // max amplitude of the non-rigid displacement (pixels)
};

struct LayeredConfig {
  int w = 320, h = 320;
  int min_layers = 2, max_layers = 5;           // foreground layers
  double min_radius = 0.08, max_radius = 0.32;  // of min(w, h)
  double frame_fraction = 0;  // share of foreground masks drawn as thin-bar frames
  LayerMotion background{24, 3, 0.05, 0.02, 1};   // the camera's motion
  LayerMotion foreground{48, 12, 0.12, 0.06, 3};  // each layer's own, on top of the camera's
  double min_translation = 0.25;
  double photo_scale_min = 0.5, photo_scale_max = 1.5;  // photo pixels per frame pixel
  double brightness = 0.1;                              // frame 2 gain in [1 - b, 1 + b]
  double contrast = 0.1;  // frame 2 contrast about its mean in [1 - c, 1 + c]
  double blur = 0;        // both frames blurred by a sigma drawn in [0, blur] (pixels)
  double noise = 0.01;    // both frames get Gaussian noise of an sd drawn in [0, noise]
  double val_fraction = 0.1;
};

Scene random_layered_scene(const LayeredConfig& cfg, const PhotoLibrary& lib, uint64_t seed);
Rendered generate_layered(const LayeredConfig& cfg, const PhotoLibrary& lib, uint64_t seed,
                          uint64_t index);

// Writes samples 1..count in the Flying Chairs layout (as write_synth_dataset, readable as
// dataset kind "synth"), on `threads` threads, plus layered.json (the configuration, the
// seed and the photo library's files and hashes).
void write_layered_dataset(const std::filesystem::path& dir, int count, const LayeredConfig& cfg,
                           const PhotoLibrary& lib, uint64_t seed, int threads = 2);

}  // namespace occ::data::synth

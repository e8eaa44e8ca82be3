#pragma once
// Training augmentation (SPEC §4, §6). A sample becomes a crop of the configured size, cut
// out of a *raw window*: the crop plus `margin` pixels on every side where the frame has
// room. The boundary dilated warp samples the raw window, so flow that points a little
// outside the crop still finds image content. p0 is the crop's offset inside the window.
// All windows of a loader share one size (raw_window_size); flips and frame swap apply to
// frames, windows, flow and masks alike; colour jitter touches the network input only.
#include <optional>
#include <string>

#include "base/rng.h"
#include "data/types.h"

namespace occ::data {

struct ColorJitter {
  double brightness = 0.3;  // gain in [1 - b, 1 + b]
  double contrast = 0.3;    // blend with the frame's mean grey, factor in [1 - c, 1 + c]
  double saturation = 0.3;  // blend with the pixel's grey, factor in [1 - s, 1 + s]
  double hue = 0.05;        // hue rotation in [-h, h] turns (YIQ chroma rotation)
  double gamma = 0.2;       // x^g with g in [1 - gamma, 1 + gamma]
};

struct AugmentConfig {
  int crop_w = 320, crop_h = 320;
  int margin = 8;      // SPEC §6: kept between crop and raw window border where the frame allows
  bool random = true;  // false: centred crop, no flips, swap or jitter (validation)
  double hflip_prob = 0.5, vflip_prob = 0.1, swap_prob = 0.5;
  bool jitter_enabled = true;
  ColorJitter jitter;
};

struct AugmentedSample {
  std::string name;
  Image in1, in2;      // network input: jittered crops
  Image crop1, crop2;  // un-jittered crops (what the losses compare)
  Image raw1, raw2;    // raw windows containing the crops
  int p0x = 0, p0y = 0;
  std::optional<FlowField> flow;  // cropped ground truth (validity in flow->valid)
  std::optional<Mask> occ;
};

// The window size for frames of w x h: crop + 2 * margin, clamped to the frame but never
// below the crop. A loader fixes it once (from its first sample) for every batch.
void raw_window_size(const AugmentConfig& cfg, int frame_w, int frame_h, int& rw, int& rh);

// Crops / flips / swaps / jitters one sample. Frames smaller than the window in a
// dimension are first scaled up (bilinear, flow values scaled) until the window fits.
AugmentedSample augment(Sample s, const AugmentConfig& cfg, int rw, int rh, Rng& rng);

// Pieces, exposed for tests and the evaluator.
Image crop_image(const Image& img, int x, int y, int w, int h);
void apply_color_jitter(Image& a, Image& b, const ColorJitter& j, Rng& rng);
Sample resize_sample(const Sample& s, int w, int h);

}  // namespace occ::data

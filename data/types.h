#pragma once
// Plain data types shared by the whole data layer. Everything is planar (CHW) so a batch is
// a straight copy into an NCHW tensor (SPEC §1).
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace occ::data {

// Every reader throws this; the message names the file and what is wrong with it.
class DataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// RGB float [0, 1], planar 3 x h x w, channel order R, G, B.
struct Image {
  int w = 0, h = 0;
  std::vector<float> data;

  Image() = default;
  Image(int w_, int h_) : w(w_), h(h_), data(size_t(3) * w_ * h_, 0.f) {}
  float* plane(int c) { return data.data() + size_t(c) * w * h; }
  const float* plane(int c) const { return data.data() + size_t(c) * w * h; }
  float& at(int c, int y, int x) { return data[(size_t(c) * h + y) * w + x]; }
  float at(int c, int y, int x) const { return data[(size_t(c) * h + y) * w + x]; }
  bool empty() const { return w == 0 || h == 0; }
};

// Planar 2 x h x w (u then v) in pixels; valid is h x w, 1 = flow known.
struct FlowField {
  int w = 0, h = 0;
  std::vector<float> data;
  std::vector<uint8_t> valid;

  FlowField() = default;
  FlowField(int w_, int h_)
      : w(w_), h(h_), data(size_t(2) * w_ * h_, 0.f), valid(size_t(w_) * h_, 1) {}
  float* u() { return data.data(); }
  float* v() { return data.data() + size_t(w) * h; }
  const float* u() const { return data.data(); }
  const float* v() const { return data.data() + size_t(w) * h; }
  size_t count_valid() const;
};

// h x w bytes; for occlusion masks 1 = occluded.
struct Mask {
  int w = 0, h = 0;
  std::vector<uint8_t> data;

  Mask() = default;
  Mask(int w_, int h_, uint8_t fill = 0) : w(w_), h(h_), data(size_t(w_) * h_, fill) {}
  uint8_t& at(int y, int x) { return data[size_t(y) * w + x]; }
  uint8_t at(int y, int x) const { return data[size_t(y) * w + x]; }
  size_t count() const;
};

// One frame pair and whatever ground truth the dataset has.
struct Sample {
  std::string name;
  Image img1, img2;
  std::optional<FlowField> flow;    // forward, frame 1 -> frame 2
  std::optional<Mask> occ;          // pixels of frame 1 with no correspondence in frame 2
  std::optional<FlowField> flow_b;  // backward, frame 2 -> frame 1 (synth, ChairsOcc)
  std::optional<Mask> occ_b;        // pixels of frame 2 with no correspondence in frame 1
  std::optional<Mask> oof;          // pixels of frame 1 whose point leaves the frame (synth)
  // Sintel's invalid mask. Kept apart from flow->valid: the usual Sintel protocol (and the
  // shared data's README figures) evaluate over all pixels.
  std::optional<Mask> invalid;
};

}  // namespace occ::data

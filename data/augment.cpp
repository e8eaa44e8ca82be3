#include "data/augment.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "data/flow_ops.h"

namespace occ::data {

void raw_window_size(const AugmentConfig& cfg, int fw, int fh, int& rw, int& rh) {
  rw = std::max(cfg.crop_w, std::min(cfg.crop_w + 2 * cfg.margin, fw));
  rh = std::max(cfg.crop_h, std::min(cfg.crop_h + 2 * cfg.margin, fh));
}

Image crop_image(const Image& img, int x, int y, int w, int h) {
  if (x < 0 || y < 0 || x + w > img.w || y + h > img.h)
    throw std::out_of_range("crop_image: window outside the image");
  Image out(w, h);
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < h; ++r)
      std::copy_n(img.plane(c) + size_t(y + r) * img.w + x, w, out.plane(c) + size_t(r) * w);
  return out;
}

namespace {

FlowField crop_flow(const FlowField& f, int x, int y, int w, int h) {
  FlowField out(w, h);
  for (int r = 0; r < h; ++r) {
    const size_t src = size_t(y + r) * f.w + x, dst = size_t(r) * w;
    std::copy_n(f.u() + src, w, out.u() + dst);
    std::copy_n(f.v() + src, w, out.v() + dst);
    std::copy_n(f.valid.data() + src, w, out.valid.data() + dst);
  }
  return out;
}

Mask crop_mask(const Mask& m, int x, int y, int w, int h) {
  Mask out(w, h);
  for (int r = 0; r < h; ++r)
    std::copy_n(m.data.data() + size_t(y + r) * m.w + x, w, out.data.data() + size_t(r) * w);
  return out;
}

void resize_plane(const float* src, int sw, int sh, float* dst, int dw, int dh, float scale) {
  cv::Mat s(sh, sw, CV_32F, const_cast<float*>(src)), d(dh, dw, CV_32F, dst);
  cv::resize(s, d, cv::Size(dw, dh), 0, 0, cv::INTER_LINEAR);  // half-pixel centres
  if (scale != 1.f) d *= scale;
}

Mask resize_mask(const Mask& m, int w, int h) {
  Mask out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      int sx = std::min(m.w - 1, int((x + 0.5) * m.w / w)),
          sy = std::min(m.h - 1, int((y + 0.5) * m.h / h));
      out.at(y, x) = m.at(sy, sx);
    }
  return out;
}

Image resize_image(const Image& img, int w, int h) {
  Image out(w, h);
  for (int c = 0; c < 3; ++c) resize_plane(img.plane(c), img.w, img.h, out.plane(c), w, h, 1.f);
  return out;
}

FlowField resize_flow(const FlowField& f, int w, int h) {
  FlowField out(w, h);
  resize_plane(f.u(), f.w, f.h, out.u(), w, h, float(w) / f.w);
  resize_plane(f.v(), f.w, f.h, out.v(), w, h, float(h) / f.h);
  Mask v(f.w, f.h);
  v.data = f.valid;
  out.valid = resize_mask(v, w, h).data;  // nearest: never invents valid pixels
  return out;
}

void clamp01(Image& img) {
  for (float& v : img.data) v = std::clamp(v, 0.f, 1.f);
}

}  // namespace

Sample resize_sample(const Sample& s, int w, int h) {
  Sample o;
  o.name = s.name;
  o.img1 = resize_image(s.img1, w, h);
  o.img2 = resize_image(s.img2, w, h);
  if (s.flow) o.flow = resize_flow(*s.flow, w, h);
  if (s.flow_b) o.flow_b = resize_flow(*s.flow_b, w, h);
  if (s.occ) o.occ = resize_mask(*s.occ, w, h);
  if (s.occ_b) o.occ_b = resize_mask(*s.occ_b, w, h);
  if (s.oof) o.oof = resize_mask(*s.oof, w, h);
  if (s.invalid) o.invalid = resize_mask(*s.invalid, w, h);
  return o;
}

void apply_color_jitter(Image& a, Image& b, const ColorJitter& j, Rng& rng) {
  // One draw for both frames: the network must still see brightness constancy.
  const double gain = rng.uniform(1 - j.brightness, 1 + j.brightness);
  const double con = rng.uniform(1 - j.contrast, 1 + j.contrast);
  const double sat = rng.uniform(1 - j.saturation, 1 + j.saturation);
  const double hue = rng.uniform(-j.hue, j.hue) * 2 * M_PI;
  const double gam = rng.uniform(1 - j.gamma, 1 + j.gamma);
  const float ch = float(std::cos(hue)), sh = float(std::sin(hue));
  for (Image* img : {&a, &b}) {
    const size_t n = size_t(img->w) * img->h;
    float *r = img->plane(0), *g = img->plane(1), *bl = img->plane(2);
    for (float& v : img->data) v = std::min(1.f, v * float(gain));
    double mean = 0;
    for (size_t i = 0; i < n; ++i) mean += 0.2989 * r[i] + 0.587 * g[i] + 0.114 * bl[i];
    const float m = float(mean / double(n));
    for (float& v : img->data) v = std::clamp(m + float(con) * (v - m), 0.f, 1.f);
    for (size_t i = 0; i < n; ++i) {
      // YIQ: scale (saturation) and rotate (hue) the chroma plane.
      float y = 0.299f * r[i] + 0.587f * g[i] + 0.114f * bl[i];
      float ii = 0.596f * r[i] - 0.274f * g[i] - 0.322f * bl[i];
      float q = 0.211f * r[i] - 0.523f * g[i] + 0.312f * bl[i];
      float i2 = float(sat) * (ch * ii - sh * q), q2 = float(sat) * (sh * ii + ch * q);
      r[i] = y + 0.956f * i2 + 0.621f * q2;
      g[i] = y - 0.272f * i2 - 0.647f * q2;
      bl[i] = y - 1.106f * i2 + 1.703f * q2;
    }
    clamp01(*img);
    for (float& v : img->data) v = std::pow(v, float(gam));
  }
}

AugmentedSample augment(Sample s, const AugmentConfig& cfg, int rw, int rh, Rng& rng) {
  if (rw < cfg.crop_w || rh < cfg.crop_h)
    throw std::invalid_argument("augment: raw window smaller than the crop");
  if (s.img1.w < rw || s.img1.h < rh) {
    const double k = std::max(double(rw) / s.img1.w, double(rh) / s.img1.h);
    s = resize_sample(s, std::max(rw, int(std::ceil(s.img1.w * k))),
                      std::max(rh, int(std::ceil(s.img1.h * k))));
  }
  // Draw every random choice up front, in a fixed order, so the stream of draws does not
  // depend on which ground truth the sample carries.
  const bool swap = cfg.random && rng.bernoulli(cfg.swap_prob);
  const bool hflip = cfg.random && rng.bernoulli(cfg.hflip_prob);
  const bool vflip = cfg.random && rng.bernoulli(cfg.vflip_prob);
  const int W = s.img1.w, H = s.img1.h;
  const int cx = cfg.random ? int(rng.uniform_int(0, W - cfg.crop_w)) : (W - cfg.crop_w) / 2;
  const int cy = cfg.random ? int(rng.uniform_int(0, H - cfg.crop_h)) : (H - cfg.crop_h) / 2;

  if (swap) {
    std::swap(s.img1, s.img2);
    std::swap(s.flow, s.flow_b);  // without a backward flow the GT is dropped
    std::swap(s.occ, s.occ_b);
    s.oof.reset();
  }
  for (int k = 0; k < 2; ++k) {
    const bool horizontal = k == 0;
    if (!(horizontal ? hflip : vflip)) continue;
    flip_image(s.img1, horizontal);
    flip_image(s.img2, horizontal);
    for (auto* f : {&s.flow, &s.flow_b})
      if (*f) flip_flow(**f, horizontal);
    for (auto* m : {&s.occ, &s.occ_b, &s.oof, &s.invalid})
      if (*m) flip_mask(**m, horizontal);
  }
  // The window keeps `margin` around the crop where the frame allows, else it is shifted
  // inward (and p0 moves off-centre).
  const int wx = std::clamp(cx - cfg.margin, 0, W - rw),
            wy = std::clamp(cy - cfg.margin, 0, H - rh);
  AugmentedSample o;
  o.name = s.name;
  o.p0x = cx - wx;
  o.p0y = cy - wy;
  o.raw1 = crop_image(s.img1, wx, wy, rw, rh);
  o.raw2 = crop_image(s.img2, wx, wy, rw, rh);
  o.crop1 = crop_image(s.img1, cx, cy, cfg.crop_w, cfg.crop_h);
  o.crop2 = crop_image(s.img2, cx, cy, cfg.crop_w, cfg.crop_h);
  if (s.flow) o.flow = crop_flow(*s.flow, cx, cy, cfg.crop_w, cfg.crop_h);
  if (s.occ) o.occ = crop_mask(*s.occ, cx, cy, cfg.crop_w, cfg.crop_h);
  o.in1 = o.crop1;
  o.in2 = o.crop2;
  if (cfg.random && cfg.jitter_enabled) apply_color_jitter(o.in1, o.in2, cfg.jitter, rng);
  return o;
}

}  // namespace occ::data

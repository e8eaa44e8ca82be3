#include "data/synth/generator.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/io_util.h"

namespace occ::data::synth {
namespace fs = std::filesystem;

namespace {

// A random motion about (cx, cy) within the range.
Affine random_motion(Rng& rng, const MotionRange& m, double cx, double cy) {
  const double ang = rng.uniform(-m.rotation, m.rotation) * M_PI / 180.0;
  const double s = 1.0 + rng.uniform(-m.zoom, m.zoom);
  return Affine::translate(rng.uniform(-m.translation, m.translation),
                           rng.uniform(-m.translation, m.translation)) *
         Affine::rotate_scale(ang, s, cx, cy);
}

Shape random_shape(Rng& rng, double r) {
  Shape s;
  if (rng.bernoulli(0.5)) {
    s.kind = Shape::kEllipse;
    s.rx = r * rng.uniform(0.6, 1.0);
    s.ry = r * rng.uniform(0.4, 1.0);
  } else {
    // Star-shaped polygon: sorted angles, jittered radii (may be concave).
    s.kind = Shape::kPolygon;
    const int n = int(rng.uniform_int(3, 8));
    std::vector<double> ang(n);
    for (auto& a : ang) a = rng.uniform(0, 2 * M_PI);
    std::sort(ang.begin(), ang.end());
    for (int i = 0; i < n; ++i) {
      const double rr = r * rng.uniform(0.45, 1.0);
      s.px.push_back(rr * std::cos(ang[i]));
      s.py.push_back(rr * std::sin(ang[i]));
    }
  }
  s.finalize();
  return s;
}

}  // namespace

void blur_image(Image& img, double sigma) {
  for (int c = 0; c < 3; ++c) {
    cv::Mat p(img.h, img.w, CV_32F, img.plane(c));
    cv::GaussianBlur(p, p, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  }
}

void write_rendered_sample(const fs::path& dir, int index, const Rendered& r) {
  const fs::path base = dir / "data" / fmt::format("{:05d}", index);
  auto f = [&](const char* suffix) { return fs::path(base.string() + suffix); };
  write_image(f("_img1.ppm"), r.img1);
  write_image(f("_img2.ppm"), r.img2);
  write_flo(f("_flow.flo"), r.flow);
  write_flo(f("_flow_b.flo"), r.flow_b);
  write_mask(f("_occ.png"), r.occ);
  write_mask(f("_occ_b.png"), r.occ_b);
  write_mask(f("_oof.png"), r.oof);
}

void write_split_list(const fs::path& dir, int count, double val_fraction) {
  std::string split;
  for (int i = 1; i <= count; ++i) {
    // Validation samples spread evenly: sample i is val when floor(i * frac) steps.
    const bool val = std::floor(i * val_fraction) != std::floor((i - 1) * val_fraction);
    split += val ? "2\n" : "1\n";
  }
  write_bytes(dir / "FlyingChairs_train_val.txt", split.data(), split.size());
}

Scene random_scene(const SynthConfig& cfg, uint64_t seed) {
  Rng rng(seed);
  Scene sc;
  sc.w = cfg.w;
  sc.h = cfg.h;
  const double cx = (cfg.w - 1) / 2.0, cy = (cfg.h - 1) / 2.0, size = std::min(cfg.w, cfg.h);
  Layer bg;
  bg.texture = Texture::random(rng, std::max(cfg.w, cfg.h) / cfg.detail, cfg.stripe_probability);
  bg.to_frame[0] = Affine{};
  bg.to_frame[1] = random_motion(rng, cfg.background, cx, cy);
  sc.layers.push_back(bg);
  const int n = int(rng.uniform_int(cfg.min_shapes, std::max(cfg.min_shapes, cfg.max_shapes)));
  for (int i = 0; i < n; ++i) {
    Layer L;
    const double r = size * rng.uniform(cfg.min_radius, cfg.max_radius);
    L.shape = random_shape(rng, r);
    L.texture = Texture::random(rng, 2 * r / cfg.detail, cfg.stripe_probability);
    // Placement in frame 1: centre anywhere in the frame, any orientation.
    const double px = rng.uniform(0, cfg.w - 1), py = rng.uniform(0, cfg.h - 1);
    L.to_frame[0] =
        Affine::translate(px, py) * Affine::rotate_scale(rng.uniform(0, 2 * M_PI), 1, 0, 0);
    // Frame 2: the shape's own motion about its centre, on top of the camera's motion.
    L.to_frame[1] = bg.to_frame[1] * random_motion(rng, cfg.foreground, px, py) * L.to_frame[0];
    sc.layers.push_back(std::move(L));
  }
  return sc;
}

Rendered generate(const SynthConfig& cfg, uint64_t seed, uint64_t index) {
  Rendered r = render(random_scene(cfg, derive_seed(seed, index, 1)));
  Rng rng(derive_seed(seed, index, 2));
  if (cfg.blur > 0) {
    blur_image(r.img1, cfg.blur);
    blur_image(r.img2, cfg.blur);
  }
  if (cfg.brightness > 0) {
    const float gain = float(rng.uniform(1 - cfg.brightness, 1 + cfg.brightness));
    for (float& v : r.img2.data) v = std::min(1.f, v * gain);
  }
  if (cfg.noise > 0)
    for (Image* img : {&r.img1, &r.img2})
      for (float& v : img->data) v = std::clamp(v + float(rng.normal() * cfg.noise), 0.f, 1.f);
  return r;
}

void write_synth_dataset(const fs::path& dir, int count, const SynthConfig& cfg, uint64_t seed) {
  if (count < 1 || count > 99999)
    throw DataError(fmt::format("{}: synth count must be 1..99999, got {}", dir.string(), count));
  check_size(cfg.w, cfg.h, "synth --size");
  std::error_code ec;
  fs::create_directories(dir / "data", ec);
  if (ec) throw DataError(fmt::format("{}: cannot create folder ({})", dir.string(), ec.message()));
  for (int i = 1; i <= count; ++i) write_rendered_sample(dir, i, generate(cfg, seed, uint64_t(i)));
  write_split_list(dir, count, cfg.val_fraction);
  auto mr = [](const MotionRange& m) {
    return nlohmann::json{
        {"translation", m.translation}, {"rotation_deg", m.rotation}, {"zoom", m.zoom}};
  };
  nlohmann::json j = {{"generator", "occflow synth"},
                      {"seed", seed},
                      {"count", count},
                      {"width", cfg.w},
                      {"height", cfg.h},
                      {"background_motion", mr(cfg.background)},
                      {"foreground_motion", mr(cfg.foreground)},
                      {"shapes", {cfg.min_shapes, cfg.max_shapes}},
                      {"radius", {cfg.min_radius, cfg.max_radius}},
                      {"noise", cfg.noise},
                      {"blur", cfg.blur},
                      {"brightness", cfg.brightness},
                      {"detail", cfg.detail},
                      {"stripes", cfg.stripe_probability},
                      {"val_fraction", cfg.val_fraction}};
  std::string js = j.dump(2) + "\n";
  write_bytes(dir / "synth.json", js.data(), js.size());
}

}  // namespace occ::data::synth

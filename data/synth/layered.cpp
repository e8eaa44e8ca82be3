#include "data/synth/layered.h"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "data/io_util.h"
#include "data/synth/generator.h"

namespace occ::data::synth {
namespace fs = std::filesystem;

namespace {

double log_uniform(Rng& rng, double lo, double hi) {
  if (hi <= lo) return hi;
  return std::exp(rng.uniform(std::log(lo), std::log(hi)));
}

// A random motion about (cx, cy): rotation, zoom and shear about the centre, then a
// translation of log-uniform magnitude in a uniform direction.
Affine random_motion(Rng& rng, const LayerMotion& m, double min_t, double cx, double cy) {
  const double ang = rng.uniform(-m.rotation, m.rotation) * M_PI / 180.0;
  const double s = 1.0 + rng.uniform(-m.zoom, m.zoom);
  const double sh = rng.uniform(-m.shear, m.shear);
  const double mag = m.translation > 0 ? log_uniform(rng, min_t, m.translation) : 0.0;
  const double dir = rng.uniform(0, 2 * M_PI);
  const Affine shear{1, sh, 0, 1, 0, 0};
  const Affine about = Affine::translate(cx, cy) * Affine::rotate_scale(ang, s, 0, 0) * shear *
                       Affine::translate(-cx, -cy);
  return Affine::translate(mag * std::cos(dir), mag * std::sin(dir)) * about;
}

// Two waves of wavelength about `scale`; amplitude x wavenumber <= 0.15 each keeps the
// displacement's Jacobian under 0.3, so Warp::invert's fixed point converges fast.
Warp random_warp(Rng& rng, double amplitude, double scale) {
  Warp w;
  if (amplitude <= 0) return w;
  for (int i = 0; i < 2; ++i) {
    Warp::Wave v;
    const double k = 2 * M_PI / (scale * rng.uniform(0.5, 2.0)), dir = rng.uniform(0, 2 * M_PI);
    v.kx = k * std::cos(dir);
    v.ky = k * std::sin(dir);
    v.phase = rng.uniform(0, 2 * M_PI);
    const double a = std::min(amplitude * rng.uniform(), 0.15 / k);
    const double adir = rng.uniform(0, 2 * M_PI);
    v.ax = a * std::cos(adir);
    v.ay = a * std::sin(adir);
    w.waves.push_back(v);
  }
  return w;
}

// A thin structure in the manner of a chair: a wide bar (the seat) with 2-6 thin bars
// (legs, 0.7-3 px half-width) from points along it, and sometimes a cross bar between two
// legs, so the layer behind shows through between them.
Shape random_frame(Rng& rng, double r) {
  Shape s;
  s.kind = Shape::kFrame;
  const double dir = rng.uniform(0, 2 * M_PI), half = r * rng.uniform(0.5, 1.0);
  const double ux = std::cos(dir), uy = std::sin(dir);
  s.ry = r * rng.uniform(0.1, 0.3);
  s.rx = rng.uniform(0.7, 3.0);
  s.px = {-half * ux, half * ux};
  s.py = {-half * uy, half * uy};
  const int legs = int(rng.uniform_int(2, 6));
  const double side = rng.bernoulli(0.5) ? 1 : -1;
  std::vector<double> mx, my;  // leg midpoints, for a cross bar
  for (int i = 0; i < legs; ++i) {
    const double t = rng.uniform(-1, 1) * half;
    const double a = dir + side * M_PI / 2 + rng.uniform(-0.5, 0.5);
    const double len = r * rng.uniform(0.6, 1.6);
    const double x0 = t * ux, y0 = t * uy, x1 = x0 + len * std::cos(a), y1 = y0 + len * std::sin(a);
    s.px.insert(s.px.end(), {x0, x1});
    s.py.insert(s.py.end(), {y0, y1});
    mx.push_back((x0 + x1) / 2);
    my.push_back((y0 + y1) / 2);
  }
  if (rng.bernoulli(0.5)) {
    s.px.insert(s.px.end(), {mx[0], mx[1]});
    s.py.insert(s.py.end(), {my[0], my[1]});
  }
  s.finalize();
  return s;
}

Shape random_mask(Rng& rng, double r, double frame_fraction) {
  // Drawn only when asked for, so scenes without frames keep their random sequence.
  if (frame_fraction > 0 && rng.uniform() < frame_fraction) return random_frame(rng, r);
  Shape s;
  const int kind = int(rng.uniform_int(0, 2));
  if (kind == 0) {
    s.kind = Shape::kEllipse;
    s.rx = r * rng.uniform(0.5, 1.0);
    s.ry = r * rng.uniform(0.3, 1.0);
  } else if (kind == 1) {
    s.kind = Shape::kPolygon;
    const int n = int(rng.uniform_int(3, 9));
    std::vector<double> ang(n);
    for (auto& a : ang) a = rng.uniform(0, 2 * M_PI);
    std::sort(ang.begin(), ang.end());
    for (int i = 0; i < n; ++i) {
      const double rr = r * rng.uniform(0.4, 1.0);
      s.px.push_back(rr * std::cos(ang[i]));
      s.py.push_back(rr * std::sin(ang[i]));
    }
  } else {
    s.kind = Shape::kBlob;
    s.rx = r * 0.75;
    const int n = int(rng.uniform_int(2, 5));
    for (int k = 0; k < n; ++k) {
      s.px.push_back(rng.uniform(0, 0.35 / (k + 1)));
      s.py.push_back(rng.uniform(0, 2 * M_PI));
    }
  }
  s.finalize();
  return s;
}

// Layer coordinates -> photo pixels: a random scale (and mirror) about a random point, so
// the span of `extent` layer pixels around the origin lands inside the photo where it fits.
Affine random_photo_map(Rng& rng, const LayeredConfig& cfg, const Photo& p, double ox, double oy,
                        double extent_x, double extent_y) {
  const double s = rng.uniform(cfg.photo_scale_min, cfg.photo_scale_max);
  const double sx = rng.bernoulli(0.5) ? -s : s;
  auto centre = [&](double n, double extent) {
    const double half = extent * s / 2;
    return n - 1 > 2 * half ? rng.uniform(half, n - 1 - half) : (n - 1) / 2.0;
  };
  const double cx = centre(p.w, extent_x), cy = centre(p.h, extent_y);
  return Affine{sx, 0, 0, s, cx - sx * ox, cy - s * oy};
}

}  // namespace

Scene random_layered_scene(const LayeredConfig& cfg, const PhotoLibrary& lib, uint64_t seed) {
  Rng rng(seed);
  Scene sc;
  sc.w = cfg.w;
  sc.h = cfg.h;
  sc.antialias = true;
  const double cx = (cfg.w - 1) / 2.0, cy = (cfg.h - 1) / 2.0, size = std::min(cfg.w, cfg.h);
  auto pick = [&]() -> const Photo& {
    return lib.photos[size_t(rng.uniform_int(0, int64_t(lib.photos.size()) - 1))];
  };
  Layer bg;
  bg.photo = &pick();
  bg.to_photo = random_photo_map(rng, cfg, *bg.photo, cx, cy, cfg.w, cfg.h);
  bg.to_frame[0] = Affine{};
  bg.to_frame[1] = random_motion(rng, cfg.background, cfg.min_translation, cx, cy);
  bg.warp = random_warp(rng, cfg.background.nonrigid, size);
  sc.layers.push_back(bg);
  const int n = int(rng.uniform_int(cfg.min_layers, std::max(cfg.min_layers, cfg.max_layers)));
  for (int i = 0; i < n; ++i) {
    Layer L;
    const double r = size * rng.uniform(cfg.min_radius, cfg.max_radius);
    L.shape = random_mask(rng, r, cfg.frame_fraction);
    L.photo = &pick();
    L.to_photo = random_photo_map(rng, cfg, *L.photo, 0, 0, 2 * r, 2 * r);
    // Placement in frame 1: centre anywhere in the frame, any orientation.
    const double px = rng.uniform(0, cfg.w - 1), py = rng.uniform(0, cfg.h - 1);
    L.to_frame[0] =
        Affine::translate(px, py) * Affine::rotate_scale(rng.uniform(0, 2 * M_PI), 1, 0, 0);
    // Frame 2: the layer's own motion about its centre, on top of the camera's motion.
    L.to_frame[1] = bg.to_frame[1] *
                    random_motion(rng, cfg.foreground, cfg.min_translation, px, py) * L.to_frame[0];
    L.warp = random_warp(rng, cfg.foreground.nonrigid, r);
    sc.layers.push_back(std::move(L));
  }
  return sc;
}

Rendered generate_layered(const LayeredConfig& cfg, const PhotoLibrary& lib, uint64_t seed,
                          uint64_t index) {
  Rendered r = render(random_layered_scene(cfg, lib, derive_seed(seed, index, 1)));
  Rng rng(derive_seed(seed, index, 2));
  const double sigma = rng.uniform(0, cfg.blur);
  if (sigma > 0.05) {
    blur_image(r.img1, sigma);
    blur_image(r.img2, sigma);
  }
  const float gain = float(rng.uniform(1 - cfg.brightness, 1 + cfg.brightness));
  const float contrast = float(rng.uniform(1 - cfg.contrast, 1 + cfg.contrast));
  double mean = 0;
  for (float v : r.img2.data) mean += v;
  mean /= double(r.img2.data.size());
  for (float& v : r.img2.data)
    v = std::clamp(float(mean) + (v * gain - float(mean)) * contrast, 0.f, 1.f);
  const double sd = rng.uniform(0, cfg.noise);
  if (sd > 0)
    for (Image* img : {&r.img1, &r.img2})
      for (float& v : img->data) v = std::clamp(v + float(rng.normal() * sd), 0.f, 1.f);
  return r;
}

void write_layered_dataset(const fs::path& dir, int count, const LayeredConfig& cfg,
                           const PhotoLibrary& lib, uint64_t seed, int threads) {
  if (count < 1 || count > 99999)
    throw DataError(fmt::format("{}: count must be 1..99999, got {}", dir.string(), count));
  check_size(cfg.w, cfg.h, "layered --size");
  std::error_code ec;
  fs::create_directories(dir / "data", ec);
  if (ec) throw DataError(fmt::format("{}: cannot create folder ({})", dir.string(), ec.message()));
  // Samples are independent, so threads take them in any order: the files are the same.
  std::atomic<int> next{1};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&] {
    for (int i; (i = next.fetch_add(1)) <= count;) {
      try {
        write_rendered_sample(dir, i, generate_layered(cfg, lib, seed, uint64_t(i)));
      } catch (...) {
        std::lock_guard lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = count + 1;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::max(1, threads); ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  write_split_list(dir, count, cfg.val_fraction);
  auto motion = [](const LayerMotion& m) {
    return nlohmann::json{{"translation", m.translation},
                          {"rotation_deg", m.rotation},
                          {"zoom", m.zoom},
                          {"shear", m.shear},
                          {"nonrigid", m.nonrigid}};
  };
  nlohmann::json photos = nlohmann::json::array();
  for (size_t i = 0; i < lib.names.size(); ++i)
    photos.push_back({{"file", lib.names[i]}, {"sha256", lib.sha256[i]}});
  nlohmann::json j = {{"generator", "occflow layered"},
                      {"seed", seed},
                      {"count", count},
                      {"width", cfg.w},
                      {"height", cfg.h},
                      {"layers", {cfg.min_layers, cfg.max_layers}},
                      {"radius", {cfg.min_radius, cfg.max_radius}},
                      {"background_motion", motion(cfg.background)},
                      {"foreground_motion", motion(cfg.foreground)},
                      {"min_translation", cfg.min_translation},
                      {"frame_fraction", cfg.frame_fraction},
                      {"photo_scale", {cfg.photo_scale_min, cfg.photo_scale_max}},
                      {"brightness", cfg.brightness},
                      {"contrast", cfg.contrast},
                      {"blur", cfg.blur},
                      {"noise", cfg.noise},
                      {"val_fraction", cfg.val_fraction},
                      {"photo_digest", lib.digest},
                      {"photos", photos},
                      {"refused", lib.refused}};
  std::string js = j.dump(2) + "\n";
  write_bytes(dir / "layered.json", js.data(), js.size());
}

}  // namespace occ::data::synth

// occflow synth: writes a synthetic dataset with exact flow and occlusion masks in the
// Flying Chairs layout (readable as dataset kind "synth" or "chairs").
#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "data/synth/generator.h"
#include "data/types.h"
#include "tools/commands.h"

namespace {

struct Opts {
  std::string out, size = "128x128", shapes = "3-6";
  int count = 100;
  uint64_t seed = 1;
  occ::data::synth::SynthConfig cfg;
} o;

// "HxW" and "N" / "MIN-MAX".
void parse_pair(const std::string& s, char sep, int& a, int& b, const char* what) {
  size_t k = s.find(sep);
  try {
    if (k == std::string::npos) {
      size_t used = 0;
      a = b = std::stoi(s, &used);
      if (used == s.size()) return;
    } else {
      size_t u1 = 0, u2 = 0;
      a = std::stoi(s.substr(0, k), &u1);
      b = std::stoi(s.substr(k + 1), &u2);
      if (u1 == k && u2 == s.size() - k - 1) return;
    }
  } catch (const std::exception&) {
  }
  throw occ::data::DataError(fmt::format("bad {} '{}'", what, s));
}

int run_synth() {
  int h = 0, w = 0;
  parse_pair(o.size, 'x', h, w, "--size (expected HxW)");
  o.cfg.h = h;
  o.cfg.w = w;
  parse_pair(o.shapes, '-', o.cfg.min_shapes, o.cfg.max_shapes, "--shapes (expected N or MIN-MAX)");
  if (o.cfg.min_shapes < 0 || o.cfg.max_shapes < o.cfg.min_shapes)
    throw occ::data::DataError(fmt::format("bad --shapes '{}'", o.shapes));
  auto t0 = std::chrono::steady_clock::now();
  occ::data::synth::write_synth_dataset(o.out, o.count, o.cfg, o.seed);
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("wrote {} pairs of {}x{} to {} in {:.2f} s (seed {})\n", o.count, w, h, o.out, s,
             o.seed);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* c = app.add_subcommand("synth",
                                   "Generate a synthetic dataset with exact flow and occlusions");
      c->add_option("--out", o.out, "Output folder (Flying Chairs layout)")->required();
      c->add_option("--count", o.count, "Number of pairs")->check(CLI::Range(1, 99999));
      c->add_option("--size", o.size, "Frame size HxW");
      c->add_option("--seed", o.seed, "Seed; sample i depends only on (seed, i)");
      c->add_option("--motion", o.cfg.foreground.translation, "Max shape translation per axis (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--rotation", o.cfg.foreground.rotation, "Max shape rotation (degrees)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--zoom", o.cfg.foreground.zoom, "Max shape zoom |s - 1|")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-motion", o.cfg.background.translation, "Max background translation (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-rotation", o.cfg.background.rotation, "Max background rotation (degrees)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-zoom", o.cfg.background.zoom, "Max background zoom |s - 1|")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--shapes", o.shapes, "Foreground shapes: N or MIN-MAX");
      c->add_option("--noise", o.cfg.noise, "Pixel noise sd (0..1 units)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--blur", o.cfg.blur, "Gaussian blur sigma (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--brightness", o.cfg.brightness, "Frame 2 gain range 1 +- b")
          ->check(CLI::Range(0.0, 0.99));
      c->add_option("--detail", o.cfg.detail,
                    "Texture detail: wavelengths divided by this (>= 1 finer)")
          ->check(CLI::PositiveNumber);
      c->add_option("--stripes", o.cfg.stripe_probability,
                    "Share of textures with soft stripes (their motion is ambiguous along them)")
          ->check(CLI::Range(0.0, 1.0));
      c->add_option("--val-fraction", o.cfg.val_fraction, "Share tagged validation")
          ->check(CLI::Range(0.0, 1.0));
      return c;
    },
    run_synth);

}  // namespace

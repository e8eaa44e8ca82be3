// occflow layered: writes a dataset of layered photo scenes (data/synth/layered.h) with
// exact flow and occlusion masks in the Flying Chairs layout (dataset kind "synth").
#include <fmt/format.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

#include "data/synth/layered.h"
#include "data/types.h"
#include "tools/arg_parse.h"
#include "tools/commands.h"

namespace {

struct Opts {
  std::string out, photos, size = "320x320", layers = "2-5";
  int count = 100, threads = 0;
  uint64_t seed = 1;
  occ::data::synth::LayeredConfig cfg;
} o;

std::string default_photo_dir() {
  if (const char* d = std::getenv("OCCFLOW_PHOTO_DIR"); d && *d) return d;
  const char* home = std::getenv("HOME");
  return std::string(home && *home ? home : "/root") + "/.cache/occflow/photos";
}

int run_layered() {
  namespace synth = occ::data::synth;
  if (!occ::tools::parse_hw(o.size, o.cfg.h, o.cfg.w) || o.cfg.h < 16 || o.cfg.w < 16)
    throw occ::data::DataError(fmt::format("bad --size '{}' (expected HxW, each >= 16)", o.size));
  {
    int64_t a = 0, b = 0;
    const bool ok = occ::tools::parse_int_or_range(o.layers, a, b);
    if (!ok || a < 0 || b < a || b > 16)
      throw occ::data::DataError(
          fmt::format("bad --layers '{}' (expected N or MIN-MAX within 0..16)", o.layers));
    o.cfg.min_layers = int(a);
    o.cfg.max_layers = int(b);
  }
  if (o.cfg.photo_scale_min > o.cfg.photo_scale_max)
    throw occ::data::DataError("bad --photo-scale: MIN must not exceed MAX");
  const std::string dir = o.photos.empty() ? default_photo_dir() : o.photos;
  auto t0 = std::chrono::steady_clock::now();
  const synth::PhotoLibrary lib = synth::load_photo_library(dir);
  for (const std::string& r : lib.refused) fmt::print("refused {}\n", r);
  const int threads =
      o.threads > 0 ? o.threads : int(std::max(1u, std::thread::hardware_concurrency()));
  synth::write_layered_dataset(o.out, o.count, o.cfg, lib, o.seed, threads);
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("wrote {} layered pairs of {}x{} from {} photos in {} to {} in {:.1f} s (seed {})\n",
             o.count, o.cfg.w, o.cfg.h, lib.photos.size(), dir, o.out, s, o.seed);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* c = app.add_subcommand("layered",
                                   "Generate layered photo scenes with exact flow and occlusions");
      auto& f = o.cfg;
      c->add_option("--out", o.out, "Output folder (Flying Chairs layout)")->required();
      c->add_option("--photos", o.photos,
                    "Photo folder (default $OCCFLOW_PHOTO_DIR or ~/.cache/occflow/photos, "
                    "filled by scripts/fetch_photos.sh)");
      c->add_option("--count", o.count, "Number of pairs")->check(CLI::Range(1, 99999));
      c->add_option("--size", o.size, "Frame size HxW");
      c->add_option("--seed", o.seed, "Seed; sample i depends only on (seed, i) and the photos");
      c->add_option("--layers", o.layers, "Foreground layers: N or MIN-MAX");
      c->add_option("--frames", f.frame_fraction,
                    "Share of foreground layers cut as chair-like frames of thin bars")
          ->check(CLI::Range(0.0, 1.0));
      c->add_option("--motion", f.foreground.translation,
                    "Max foreground translation (px; log-uniform magnitude)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--rotation", f.foreground.rotation, "Max foreground rotation (degrees)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--zoom", f.foreground.zoom, "Max foreground zoom |s - 1|")
          ->check(CLI::Range(0.0, 0.5));
      c->add_option("--shear", f.foreground.shear, "Max foreground shear")
          ->check(CLI::Range(0.0, 0.5));
      c->add_option("--nonrigid", f.foreground.nonrigid,
                    "Max foreground non-rigid displacement (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-motion", f.background.translation, "Max camera translation (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-rotation", f.background.rotation, "Max camera rotation (degrees)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--bg-zoom", f.background.zoom, "Max camera zoom |s - 1|")
          ->check(CLI::Range(0.0, 0.5));
      c->add_option("--bg-shear", f.background.shear, "Max camera shear")
          ->check(CLI::Range(0.0, 0.5));
      c->add_option("--bg-nonrigid", f.background.nonrigid,
                    "Max background non-rigid displacement (px)")
          ->check(CLI::NonNegativeNumber);
      c->add_option("--min-motion", f.min_translation, "Smallest translation magnitude (px)")
          ->check(CLI::PositiveNumber);
      c->add_option("--photo-scale-min", f.photo_scale_min, "Photo pixels per frame pixel, min")
          ->check(CLI::Range(0.05, 20.0));
      c->add_option("--photo-scale-max", f.photo_scale_max, "Photo pixels per frame pixel, max")
          ->check(CLI::Range(0.05, 20.0));
      c->add_option("--brightness", f.brightness, "Frame 2 gain range 1 +- b")
          ->check(CLI::Range(0.0, 0.99));
      c->add_option("--contrast", f.contrast, "Frame 2 contrast range 1 +- c")
          ->check(CLI::Range(0.0, 0.99));
      c->add_option("--blur", f.blur, "Max Gaussian blur sigma of both frames (px)")
          ->check(CLI::Range(0.0, 20.0));
      c->add_option("--noise", f.noise, "Max pixel noise sd (0..1 units)")
          ->check(CLI::Range(0.0, 1.0));
      c->add_option("--val-fraction", f.val_fraction, "Share tagged validation")
          ->check(CLI::Range(0.0, 1.0));
      c->add_option("--threads", o.threads, "Generator threads (default: all cores)")
          ->check(CLI::Range(0, 256));
      return c;
    },
    run_layered);

}  // namespace

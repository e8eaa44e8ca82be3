#include "train/adapt_config.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "train/config_json.h"

namespace occ::train {

using net::ConfigError;
using nlohmann::json;

AugmentConfig AdaptConfig::no_augmentation() {
  // The frames to adapt on are the frames to predict: no flips, swap or colour jitter
  // (docs/INFERENCE.md measures them).
  AugmentConfig a;
  a.hflip = a.vflip = a.swap = false;
  a.brightness = a.contrast = a.saturation = a.hue = a.gamma = 0.0f;
  return a;
}

AdaptConfig AdaptConfig::from_json(const json& j, AdaptConfig c) {
  const std::string p = "adapt.";
  only(j, p,
       {"steps", "lr", "lr_schedule", "lr_final", "batch", "max_crop_pixels", "margin", "seed",
        "bdw", "exclude_occlusion", "inpainting", "refine", "lambdas", "augment", "early_stop",
        "max_bad_steps"});
  field(j, p, "steps", c.steps);
  field(j, p, "lr", c.lr);
  field(j, p, "lr_schedule", c.lr_schedule);
  field(j, p, "lr_final", c.lr_final);
  field(j, p, "batch", c.batch);
  field(j, p, "max_crop_pixels", c.max_crop_pixels);
  field(j, p, "margin", c.margin);
  field(j, p, "seed", c.seed);
  field(j, p, "bdw", c.bdw);
  field(j, p, "exclude_occlusion", c.exclude_occlusion);
  field(j, p, "inpainting", c.inpainting);
  if (j.contains("refine")) {
    if (j["refine"].is_null()) {
      c.refine.reset();
    } else {
      bool r = false;
      field(j, p, "refine", r);
      c.refine = r;
    }
  }
  if (j.contains("lambdas")) {
    if (j["lambdas"].is_null()) {
      c.lambdas.reset();
    } else {
      Lambdas l;  // SPEC's, overlaid
      lambdas_from_json(j["lambdas"], p + "lambdas.", l);
      c.lambdas = l;
    }
  }
  if (j.contains("augment")) augment_from_json(j["augment"], p + "augment.", c.augment);
  if (j.contains("early_stop")) {
    const json& e = j["early_stop"];
    const std::string q = p + "early_stop.";
    only(e, q, {"enabled", "window", "patience", "min_fall"});
    field(e, q, "enabled", c.early_stop.enabled);
    field(e, q, "window", c.early_stop.window);
    field(e, q, "patience", c.early_stop.patience);
    field(e, q, "min_fall", c.early_stop.min_fall);
  }
  field(j, p, "max_bad_steps", c.max_bad_steps);
  c.validate();
  return c;
}

AdaptConfig AdaptConfig::from_json(const json& j) {
  return from_json(j, AdaptConfig{});
}

json AdaptConfig::to_json() const {
  return {{"steps", steps},
          {"lr", lr},
          {"lr_schedule", lr_schedule},
          {"lr_final", lr_final},
          {"batch", batch},
          {"max_crop_pixels", max_crop_pixels},
          {"margin", margin},
          {"seed", seed},
          {"bdw", bdw},
          {"exclude_occlusion", exclude_occlusion},
          {"inpainting", inpainting},
          {"refine", refine ? json(*refine) : json(nullptr)},
          {"lambdas", lambdas ? lambdas_to_json(*lambdas) : json(nullptr)},
          {"augment", augment_to_json(augment)},
          {"early_stop",
           {{"enabled", early_stop.enabled},
            {"window", early_stop.window},
            {"patience", early_stop.patience},
            {"min_fall", early_stop.min_fall}}},
          {"max_bad_steps", max_bad_steps}};
}

void AdaptConfig::validate() const {
  if (steps < 0 || steps > 1000000)
    throw ConfigError(fmt::format("config field 'adapt.steps' must be 0..1000000, is {}", steps));
  if (!(lr >= 0.0f && lr <= 1.0f))
    throw ConfigError(fmt::format("config field 'adapt.lr' must be in [0, 1], is {}", lr));
  if (lr_schedule != "constant" && lr_schedule != "cosine")
    throw ConfigError(fmt::format(
        "config field 'adapt.lr_schedule' must be \"constant\" or \"cosine\", is \"{}\"",
        lr_schedule));
  if (!(lr_final >= 0.0f && lr_final <= 1.0f))
    throw ConfigError(
        fmt::format("config field 'adapt.lr_final' must be in [0, 1], is {}", lr_final));
  if (batch < 1 || batch > 64)
    throw ConfigError(fmt::format("config field 'adapt.batch' must be 1..64, is {}", batch));
  if (max_crop_pixels < 64 * 64 || int64_t(max_crop_pixels) * batch > kMaxBatchPixels)
    throw ConfigError(fmt::format(
        "config field 'adapt.max_crop_pixels' must be at least 4096 (one 64 x 64 crop) and at "
        "most {} / batch, is {}",
        kMaxBatchPixels, max_crop_pixels));
  if (margin < 0 || margin > 256)
    throw ConfigError(fmt::format("config field 'adapt.margin' must be 0..256, is {}", margin));
  if (lambdas) {
    const Lambdas& l = *lambdas;
    if (!(l.photo >= 0) || !(l.census >= 0) || !(l.inpaint >= 0) || !(l.smooth >= 0) ||
        !(l.smooth_edge >= 0) || !std::isfinite(l.smooth_edge) || !(l.multiscale >= 0) ||
        !std::isfinite(l.multiscale))
      throw ConfigError("config field 'adapt.lambdas' must all be >= 0");
  }
  if (inpainting && refine.has_value() && !*refine)
    throw ConfigError(
        "config field 'adapt.inpainting' needs 'refine' on (the loss trains the refinement "
        "block)");
  check_augment(augment, "adapt.augment");
  if (early_stop.window < 1 || early_stop.window > 100000)
    throw ConfigError(fmt::format("config field 'adapt.early_stop.window' must be 1..100000, is {}",
                                  early_stop.window));
  if (early_stop.patience < 1 || early_stop.patience > 1000)
    throw ConfigError(fmt::format("config field 'adapt.early_stop.patience' must be 1..1000, is {}",
                                  early_stop.patience));
  if (!(early_stop.min_fall >= 0.0f && early_stop.min_fall < 1.0f))
    throw ConfigError(fmt::format(
        "config field 'adapt.early_stop.min_fall' must be in [0, 1), is {}", early_stop.min_fall));
  if (max_bad_steps < 1 || max_bad_steps > 1000)
    throw ConfigError(
        fmt::format("config field 'adapt.max_bad_steps' must be 1..1000, is {}", max_bad_steps));
}

AdaptCrop adapt_crop(int frame_w, int frame_h, int max_crop_pixels) {
  auto down64 = [](double v) { return std::max(64, int(v / 64.0) * 64); };
  AdaptCrop c;
  c.w = std::min(down64(frame_w), kMaxCropSide);
  c.h = std::min(down64(frame_h), kMaxCropSide);
  if (int64_t(c.w) * c.h <= max_crop_pixels) return c;
  // Random crops of about max_crop_pixels in the frame's aspect (each side a multiple of
  // 64, never past the frame), shrunk until they fit the budget.
  c.whole = false;
  const double s = std::sqrt(double(max_crop_pixels) / (double(c.w) * c.h));
  int w = std::min(c.w, down64(c.w * s)), h = std::min(c.h, down64(c.h * s));
  while (int64_t(w) * h > max_crop_pixels && (w > 64 || h > 64)) (w >= h ? w : h) -= 64;
  // The area the rounding left: give it back to the side with room.
  while (w + 64 <= c.w && int64_t(w + 64) * h <= max_crop_pixels && w <= h * 4) w += 64;
  while (h + 64 <= c.h && int64_t(w) * (h + 64) <= max_crop_pixels && h <= w * 4) h += 64;
  c.w = w;
  c.h = h;
  return c;
}

TrainConfig adapt_train_config(const AdaptConfig& a, const net::ModelConfig& model,
                               const ModelTraining& trained, const AdaptCrop& crop) {
  TrainConfig c;
  c.model = model;
  c.train = {{"adapt", "-", "", 0}};
  c.val = {};
  c.crop_h = crop.h;
  c.crop_w = crop.w;
  c.margin = a.margin;
  c.batch = a.batch;
  c.seed = a.seed;
  c.augment = a.augment;
  StageConfig s;
  s.name = "adapt";
  s.steps = a.steps;
  s.lr = a.lr;
  s.lr_schedule = a.lr_schedule;
  s.lr_final = a.lr_final;
  s.refine = a.refine.value_or(trained.refine) || a.inpainting;
  s.bdw = a.bdw;
  s.exclude_occlusion = a.exclude_occlusion;
  s.inpainting = a.inpainting;
  s.lambdas = a.lambdas.value_or(trained.lambdas);
  c.stages = {s};
  c.max_bad_steps = a.max_bad_steps;
  return c;
}

}  // namespace occ::train

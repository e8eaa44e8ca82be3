#pragma once
// The recipe of test-time adaptation (`occflow infer --adapt N`, docs/INFERENCE.md): a
// few unsupervised steps on the user's own frames before predicting them. One typed place
// for every knob; the defaults are the measured ones of docs/INFERENCE.md ("Test-time
// adaptation"). JSON: `--adapt-config FILE` overlays any of these fields.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "train/train_config.h"

namespace occ::train {

struct EarlyStop {
  // The loss is averaged over windows of this many steps; the run stops once `patience`
  // windows in a row have not lowered the best window mean by `min_fall` (relative).
  int window = 50;
  int patience = 3;
  float min_fall = 0.001f;
  bool enabled = true;
};

struct AdaptConfig {
  int steps = 200;  // N: the most steps run (--adapt N)
  float lr = 2e-4f;
  std::string lr_schedule = "constant";  // or "cosine" (StageConfig::lr_at)
  float lr_final = 0.1f;
  int batch = 1;
  // Crop policy: the whole frame (each side rounded down to a multiple of 64) while it has
  // at most this many pixels, else random crops of about this area in the frame's aspect.
  int max_crop_pixels = 320 * 320;
  int margin = 8;  // raw window around the crop (SPEC §6, the boundary dilated warp)
  uint64_t seed = 1;
  // SPEC §6 stage switches for the adaptation's stage. refine: unset = the model's own
  // (its metadata "refine"), so a stage-1 model is not trained through an untrained block.
  bool bdw = true, exclude_occlusion = false, inpainting = false;
  std::optional<bool> refine;
  // The losses' weights. Unset: the model's own, those of the stage that trained it last
  // (its metadata "lambdas": `occflow train` writes them, `occflow export` keeps them), so
  // the adaptation goes on with the objective the model learned; SPEC's for a model without
  // them. A "lambdas" object sets them, its missing fields SPEC's defaults.
  std::optional<Lambdas> lambdas;
  AugmentConfig augment = no_augmentation();
  EarlyStop early_stop;
  int max_bad_steps = 1;  // non-finite steps in a row before the adaptation stops

  static AugmentConfig no_augmentation();
  // Overlays `j` on `base`; unknown or mistyped fields are a ConfigError naming them.
  static AdaptConfig from_json(const nlohmann::json& j, AdaptConfig base);
  static AdaptConfig from_json(const nlohmann::json& j);
  nlohmann::json to_json() const;
  void validate() const;
};

// The crop (multiples of 64) adaptation trains on for frames of w x h.
struct AdaptCrop {
  int w = 64, h = 64;
  bool whole = true;  // the whole frame (rounded down to 64) rather than random crops
};
AdaptCrop adapt_crop(int frame_w, int frame_h, int max_crop_pixels);

// What a model file says of its own training, which the recipe's unset fields take.
struct ModelTraining {
  bool refine = true;  // the refinement block trained (metadata "refine")
  Lambdas lambdas;     // its last stage's loss weights (metadata "lambdas"), else SPEC's
};

// The training configuration of the adaptation's single stage, for StepGraph and Loader.
TrainConfig adapt_train_config(const AdaptConfig& a, const net::ModelConfig& model,
                               const ModelTraining& trained, const AdaptCrop& crop);

}  // namespace occ::train

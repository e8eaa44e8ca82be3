#pragma once
// The training run's configuration (JSON; every field also settable by a flag). The
// default is the paper's three-stage schedule (SPEC §6) on the `paper` preset; the demo
// overrides sizes and steps.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "loss/unsupervised.h"
#include "net/config.h"

namespace occ::train {

using Lambdas = loss::Lambdas;

struct DatasetRef {
  std::string kind;  // chairs | sintel-clean | sintel-final | kitti2012 | kitti2015 | middlebury |
                     // frames | video | synth
  std::string root;
  std::string split = "train";
  int max_pairs = 0;  // 0: all
  bool operator==(const DatasetRef&) const = default;
};

struct StageConfig {
  std::string name;
  int steps = 0;
  float lr = 1e-4f;
  bool refine = false, bdw = true, exclude_occlusion = false, inpainting = false;
  Lambdas lambdas;
  // The learning rate over the stage: "constant" (lr throughout) or "cosine" (from lr at
  // the stage's first step down to lr * lr_final at its last, half a cosine).
  std::string lr_schedule = "constant";
  float lr_final = 0.1f;
  // The stage's own training sets (a curriculum: later stages on other data); empty: the
  // run's "train". The loader is rebuilt at the stage's first step, so a run resumed in
  // the stage draws the same batches as a straight one.
  std::vector<DatasetRef> train = {};
  float lr_at(int step_in_stage) const;
};

struct AugmentConfig {
  bool hflip = true, vflip = true, swap = true;
  float brightness = 0.2f, contrast = 0.2f, saturation = 0.2f, hue = 0.05f, gamma = 0.1f;
};

// The "augment" object of a config (`path` ends in '.': "augment.", "adapt.augment."),
// read strictly; check_augment holds the colour jitter amplitudes to [0, 1], naming `what`.
void augment_from_json(const nlohmann::json& j, const std::string& path, AugmentConfig& a);
nlohmann::json augment_to_json(const AugmentConfig& a);
void check_augment(const AugmentConfig& a, const std::string& what);

// Steps of the demo's single stage: about 4.5 minutes on an idle 2-core lavapipe machine,
// so the whole `occflow demo` stays well within 10 (docs/TRAINING.md).
inline constexpr int kDemoSteps = 960;

// Bounds validate() holds a config to (engine sizes are 32-bit; steps index an int).
inline constexpr int kMaxCropSide = 4096;
inline constexpr int64_t kMaxBatchPixels = int64_t(1) << 24;
inline constexpr int64_t kMaxTotalSteps = 1000000000;

struct TrainConfig {
  net::ModelConfig model = net::ModelConfig::preset_named("paper");
  std::vector<DatasetRef> train;
  DatasetRef val;  // kind empty: no validation
  int crop_h = 320, crop_w = 320, margin = 8, batch = 4;
  uint64_t seed = 1;
  AugmentConfig augment;
  float alpha1 = 0.05f, alpha2 = 0.5f;
  float weight_decay = 0.0f;
  // Multiplies the flow-predicting convs at initialisation (net::OccInpFlow::initialize);
  // 1 (default) is SPEC §2.5's init. Not SPEC: a research switch (docs/TRAINING.md).
  float flow_head_init_scale = 1.0f;
  // A model or checkpoint file whose weights start the run instead of the initialisation
  // (fine-tuning; Adam's moments start at zero, the step at 0). Empty: none. --resume wins.
  std::string init_weights;
  std::vector<StageConfig> stages;
  int log_interval = 10, val_interval = 500, checkpoint_interval = 500, keep_last = 3;
  int max_bad_steps = 20;  // consecutive non-finite steps before the run stops
  bool skip_bad_samples = false;
  std::string out_dir = "runs/occflow";
  std::string device;
  int loader_threads = 2;

  static TrainConfig defaults();  // paper preset, SPEC §6 stages
  static TrainConfig demo(const std::string& out_dir);
  // Overlays `j` on `base`; any unknown or mistyped field is a ConfigError naming it.
  static TrainConfig from_json(const nlohmann::json& j, TrainConfig base = defaults());
  nlohmann::json to_json() const;
  void validate() const;
  int total_steps() const;
  // The sets stage `i` trains on (its own "train", else the run's).
  const std::vector<DatasetRef>& train_of(size_t i) const;
  // The stage that global step `step` belongs to (the last one past the end).
  size_t stage_at(int step) const;
};

// The paper's schedule: stage 1 lr 1e-4 without refinement and occlusion exclusion,
// stage 2 lr 1e-5 with exclusion, stage 3 lr 1e-5 with refinement and the inpainting loss.
std::vector<StageConfig> paper_stages(int steps1, int steps2, int steps3);

}  // namespace occ::train

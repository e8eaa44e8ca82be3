#include "train/train_config.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "net/json_read.h"
#include "train/config_json.h"

namespace occ::train {

using net::ConfigError;
using nlohmann::json;

namespace {

DatasetRef dataset_from(const json& j, const std::string& path) {
  DatasetRef d;
  only(j, path + ".", {"kind", "root", "split", "max_pairs"});
  field(j, path + ".", "kind", d.kind);
  field(j, path + ".", "root", d.root);
  field(j, path + ".", "split", d.split);
  field(j, path + ".", "max_pairs", d.max_pairs);
  return d;
}

json dataset_to(const DatasetRef& d) {
  return {{"kind", d.kind}, {"root", d.root}, {"split", d.split}, {"max_pairs", d.max_pairs}};
}

// A list of datasets (the run's "train", a stage's own); `path` names it in errors.
std::vector<DatasetRef> datasets_from(const json& j, const std::string& path) {
  if (!j.is_array())
    throw ConfigError(fmt::format("config field '{}' must be a list of datasets", path));
  std::vector<DatasetRef> v;
  for (size_t i = 0; i < j.size(); ++i)
    v.push_back(dataset_from(j[i], fmt::format("{}[{}]", path, i)));
  return v;
}

json datasets_to(const std::vector<DatasetRef>& v) {
  json a = json::array();
  for (const auto& d : v) a.push_back(dataset_to(d));
  return a;
}

void check_datasets(const std::vector<DatasetRef>& v, const std::string& path) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i].max_pairs < 0)
      throw ConfigError(fmt::format("config field '{}[{}].max_pairs' must be >= 0", path, i));
    if (v[i].kind.empty() || v[i].root.empty())
      throw ConfigError(fmt::format("config field '{}[{}]' needs a kind and a root", path, i));
  }
}

}  // namespace

std::vector<StageConfig> paper_stages(int s1, int s2, int s3) {
  StageConfig a{"stage1", s1, 1e-4f, false, true, false, false, {}};
  StageConfig b{"stage2", s2, 1e-5f, false, true, true, false, {}};
  StageConfig c{"stage3", s3, 1e-5f, true, true, true, true, {}};
  return {a, b, c};
}

TrainConfig TrainConfig::defaults() {
  TrainConfig c;
  c.train = {{"chairs", "data/FlyingChairs_release", "train", 0}};
  c.val = {"chairs", "data/FlyingChairs_release", "val", 64};
  c.stages = paper_stages(200000, 100000, 100000);
  return c;
}

void augment_from_json(const json& a, const std::string& p, AugmentConfig& c) {
  only(a, p, {"hflip", "vflip", "swap", "brightness", "contrast", "saturation", "hue", "gamma"});
  field(a, p, "hflip", c.hflip);
  field(a, p, "vflip", c.vflip);
  field(a, p, "swap", c.swap);
  field(a, p, "brightness", c.brightness);
  field(a, p, "contrast", c.contrast);
  field(a, p, "saturation", c.saturation);
  field(a, p, "hue", c.hue);
  field(a, p, "gamma", c.gamma);
}

json augment_to_json(const AugmentConfig& a) {
  return {{"hflip", a.hflip},       {"vflip", a.vflip},
          {"swap", a.swap},         {"brightness", a.brightness},
          {"contrast", a.contrast}, {"saturation", a.saturation},
          {"hue", a.hue},           {"gamma", a.gamma}};
}

void check_augment(const AugmentConfig& a, const std::string& what) {
  for (float v : {a.brightness, a.contrast, a.saturation, a.hue, a.gamma})
    if (!(v >= 0 && v <= 1))
      throw ConfigError(fmt::format(
          "config field '{}': brightness, contrast, saturation, hue and gamma must be in "
          "[0, 1], one is {}",
          what, v));
}

namespace {

// `lite`'s layout at widths of 8 and 16 (a tenth of its multiply-adds): 3.7 steps a second
// where `lite` takes 1.5, and within ten minutes the extra steps are worth more than the
// width (docs/experiments/twin-demo-recipe.md, fifth series).
net::ModelConfig demo_model() {
  net::ModelConfig m = net::ModelConfig::preset_named("lite");
  m.preset = "custom";
  m.pyramid_channels = {8, 16, 16, 16, 16, 16};
  m.nc = 8;
  m.estimator_widths = {16, 16, 16, 16, 16};
  m.context_widths = {16, 16, 16, 16, 16, 16};
  m.appflow_encoder = {8, 8};
  m.appflow_estimator = {8, 8, 8, 8, 8};
  m.appflow_context = {8, 8, 8, 8, 8, 8};
  return m;
}

}  // namespace

TrainConfig TrainConfig::demo(const std::string& out_dir) {
  // The recipe of docs/TRAINING.md ("The demo's recipe"): a narrow model on 64 x 64 crops
  // of batch 4, stage 1 only (the refinement of stages 2 and 3 needs far more than ten
  // minutes to pay off), Adam at 1e-3 with a cosine decay that ends on a settled model.
  TrainConfig c;
  c.model = demo_model();
  c.crop_h = c.crop_w = 64;
  c.batch = 4;
  c.out_dir = out_dir;
  c.train = {{"synth", out_dir + "/synth-train", "train", 0}};
  c.val = {"synth", out_dir + "/synth-val", "train", 0};
  StageConfig s1 = paper_stages(kDemoSteps, 0, 0)[0];
  s1.lr = 1e-3f;
  s1.lr_schedule = "cosine";
  s1.lr_final = 0.05f;
  c.stages = {s1};
  // Not SPEC (docs/experiments/twin-demo-recipe.md, fourth series): the flow heads start at
  // a tenth of SPEC's draw, so the untrained network predicts ~2.5 px instead of ~25 px, and
  // no colour jitter (with the small initial flows it only slows learning).
  c.flow_head_init_scale = 0.1f;
  c.augment.brightness = c.augment.contrast = c.augment.saturation = c.augment.hue =
      c.augment.gamma = 0.0f;
  c.val_interval = kDemoSteps / 4;
  c.checkpoint_interval = kDemoSteps / 4;
  c.log_interval = 10;
  return c;
}

float StageConfig::lr_at(int k) const {
  if (lr_schedule != "cosine" || steps <= 1) return lr;
  const double t = double(std::clamp(k, 0, steps - 1)) / double(steps - 1);
  return float(lr * (lr_final + (1.0 - lr_final) * 0.5 * (1.0 + std::cos(M_PI * t))));
}

const std::vector<DatasetRef>& TrainConfig::train_of(size_t i) const {
  return stages.at(i).train.empty() ? train : stages[i].train;
}

size_t TrainConfig::stage_at(int step) const {
  int end = 0;
  for (size_t i = 0; i < stages.size(); ++i) {
    end += stages[i].steps;
    if (step < end) return i;
  }
  return stages.empty() ? 0 : stages.size() - 1;
}

int TrainConfig::total_steps() const {
  int t = 0;
  for (const auto& s : stages) t += s.steps;
  return t;
}

TrainConfig TrainConfig::from_json(const json& j, TrainConfig c) {
  only(j, "",
       {"model",
        "train",
        "val",
        "crop",
        "margin",
        "batch",
        "seed",
        "augment",
        "alpha1",
        "alpha2",
        "weight_decay",
        "flow_head_init_scale",
        "init_weights",
        "stages",
        "log_interval",
        "val_interval",
        "checkpoint_interval",
        "keep_last",
        "max_bad_steps",
        "skip_bad_samples",
        "out_dir",
        "device",
        "loader_threads"});
  if (j.contains("model")) {
    const json& m = j["model"];
    try {
      c.model = m.is_string() ? net::ModelConfig::preset_named(m.get<std::string>())
                              : net::ModelConfig::from_json(m);
    } catch (const ConfigError& e) {
      throw ConfigError(std::string("config field 'model': ") + e.what());
    }
  }
  if (j.contains("train")) c.train = datasets_from(j["train"], "train");
  if (j.contains("val")) {
    if (j["val"].is_null())
      c.val = {};
    else
      c.val = dataset_from(j["val"], "val");
  }
  if (j.contains("crop")) {
    std::vector<int> crop;
    field(j, "", "crop", crop);
    if (crop.size() != 2) throw ConfigError("config field 'crop' must be [height, width]");
    c.crop_h = crop[0];
    c.crop_w = crop[1];
  }
  field(j, "", "margin", c.margin);
  field(j, "", "batch", c.batch);
  field(j, "", "seed", c.seed);
  if (j.contains("augment")) augment_from_json(j["augment"], "augment.", c.augment);
  field(j, "", "alpha1", c.alpha1);
  field(j, "", "alpha2", c.alpha2);
  field(j, "", "weight_decay", c.weight_decay);
  field(j, "", "flow_head_init_scale", c.flow_head_init_scale);
  field(j, "", "init_weights", c.init_weights);
  if (j.contains("stages")) {
    if (!j["stages"].is_array()) throw ConfigError("config field 'stages' must be a list");
    c.stages.clear();
    for (size_t i = 0; i < j["stages"].size(); ++i) {
      const json& s = j["stages"][i];
      std::string p = fmt::format("stages[{}].", i);
      only(s, p,
           {"name", "steps", "lr", "lr_schedule", "lr_final", "refine", "bdw", "exclude_occlusion",
            "inpainting", "lambdas", "train"});
      StageConfig st;
      st.name = fmt::format("stage{}", i + 1);
      field(s, p, "name", st.name);
      field(s, p, "steps", st.steps);
      field(s, p, "lr", st.lr);
      field(s, p, "lr_schedule", st.lr_schedule);
      field(s, p, "lr_final", st.lr_final);
      if (st.lr_schedule != "constant" && st.lr_schedule != "cosine")
        throw ConfigError(fmt::format(
            "config field '{}lr_schedule' must be \"constant\" or \"cosine\", is \"{}\"", p,
            st.lr_schedule));
      if (!(st.lr_final >= 0.0f && st.lr_final <= 1.0f))
        throw ConfigError(
            fmt::format("config field '{}lr_final' must be in [0, 1], is {}", p, st.lr_final));
      field(s, p, "refine", st.refine);
      field(s, p, "bdw", st.bdw);
      field(s, p, "exclude_occlusion", st.exclude_occlusion);
      field(s, p, "inpainting", st.inpainting);
      if (s.contains("lambdas")) lambdas_from_json(s["lambdas"], p + "lambdas.", st.lambdas);
      if (s.contains("train")) st.train = datasets_from(s["train"], p + "train");
      c.stages.push_back(st);
    }
  }
  field(j, "", "log_interval", c.log_interval);
  field(j, "", "val_interval", c.val_interval);
  field(j, "", "checkpoint_interval", c.checkpoint_interval);
  field(j, "", "keep_last", c.keep_last);
  field(j, "", "max_bad_steps", c.max_bad_steps);
  field(j, "", "skip_bad_samples", c.skip_bad_samples);
  field(j, "", "out_dir", c.out_dir);
  field(j, "", "device", c.device);
  field(j, "", "loader_threads", c.loader_threads);
  c.validate();
  return c;
}

json TrainConfig::to_json() const {
  json m = model.to_json();
  m["preset"] = model.preset;
  json st = json::array();
  for (const auto& s : stages) {
    st.push_back({{"name", s.name},
                  {"steps", s.steps},
                  {"lr", s.lr},
                  {"lr_schedule", s.lr_schedule},
                  {"lr_final", s.lr_final},
                  {"refine", s.refine},
                  {"bdw", s.bdw},
                  {"exclude_occlusion", s.exclude_occlusion},
                  {"inpainting", s.inpainting},
                  {"lambdas", lambdas_to_json(s.lambdas)}});
    // Written only where set, so other configs read as before.
    if (!s.train.empty()) st.back()["train"] = datasets_to(s.train);
  }
  return {{"model", m},
          {"train", datasets_to(train)},
          {"val", val.kind.empty() ? json(nullptr) : dataset_to(val)},
          {"crop", {crop_h, crop_w}},
          {"margin", margin},
          {"batch", batch},
          {"seed", seed},
          {"augment", augment_to_json(augment)},
          {"alpha1", alpha1},
          {"alpha2", alpha2},
          {"weight_decay", weight_decay},
          {"flow_head_init_scale", flow_head_init_scale},
          {"init_weights", init_weights},
          {"stages", st},
          {"log_interval", log_interval},
          {"val_interval", val_interval},
          {"checkpoint_interval", checkpoint_interval},
          {"keep_last", keep_last},
          {"max_bad_steps", max_bad_steps},
          {"skip_bad_samples", skip_bad_samples},
          {"out_dir", out_dir},
          {"device", device},
          {"loader_threads", loader_threads}};
}

void TrainConfig::validate() const {
  model.validate();
  if (crop_h <= 0 || crop_w <= 0 || crop_h % 64 || crop_w % 64)
    throw ConfigError(fmt::format("config field 'crop' must be positive multiples of 64, got {}x{}",
                                  crop_h, crop_w));
  if (margin < 0 || margin > 256) throw ConfigError("config field 'margin' must be 0..256");
  if (crop_h > kMaxCropSide || crop_w > kMaxCropSide)
    throw ConfigError(fmt::format("config field 'crop' is {}x{}; each side must be at most {}",
                                  crop_h, crop_w, kMaxCropSide));
  if (batch <= 0 || batch > 256) throw ConfigError("config field 'batch' must be 1..256");
  // Sizes inside the engine are 32-bit: a batch past this many crop pixels would overflow
  // them long before it fit in memory.
  if (int64_t(batch) * crop_h * crop_w > kMaxBatchPixels)
    throw ConfigError(fmt::format(
        "config fields 'batch' x 'crop' give {} x {} x {} = {} pixels a step; at most {} fit",
        batch, crop_h, crop_w, int64_t(batch) * crop_h * crop_w, kMaxBatchPixels));
  check_datasets(train, "train");
  if (val.max_pairs < 0) throw ConfigError("config field 'val.max_pairs' must be >= 0");
  for (size_t i = 0; i < stages.size(); ++i)
    check_datasets(stages[i].train, fmt::format("stages[{}].train", i));
  if (train.empty()) throw ConfigError("config field 'train' names no dataset");
  if (stages.empty()) throw ConfigError("config field 'stages' is empty");
  int64_t total = 0;
  for (size_t i = 0; i < stages.size(); ++i) {
    if (stages[i].steps < 0)
      throw ConfigError(fmt::format("config field 'stages[{}].steps' is negative", i));
    total += stages[i].steps;
    const Lambdas& l = stages[i].lambdas;
    if (!(l.photo >= 0) || !(l.census >= 0) || !(l.inpaint >= 0) || !(l.smooth >= 0) ||
        !(l.smooth_edge >= 0) || !std::isfinite(l.smooth_edge) || !(l.multiscale >= 0) ||
        !std::isfinite(l.multiscale))
      throw ConfigError(fmt::format("config field 'stages[{}].lambdas' must all be >= 0", i));
    if (!(stages[i].lr >= 0) || stages[i].lr > 1)
      throw ConfigError(fmt::format("config field 'stages[{}].lr' must be in [0, 1]", i));
    if (stages[i].inpainting && !stages[i].refine)
      throw ConfigError(
          fmt::format("config field 'stages[{}].inpainting' needs 'refine' on (the loss trains the "
                      "refinement block)",
                      i));
  }
  if (total > kMaxTotalSteps)
    throw ConfigError(
        fmt::format("config field 'stages' sums to {} steps; at most {}", total, kMaxTotalSteps));
  if (log_interval <= 0) throw ConfigError("config field 'log_interval' must be positive");
  if (max_bad_steps < 1) throw ConfigError("config field 'max_bad_steps' must be at least 1");
  if (!(weight_decay >= 0))
    throw ConfigError(fmt::format("config field 'weight_decay' must be >= 0, is {}", weight_decay));
  if (!(flow_head_init_scale >= 0 && flow_head_init_scale <= 1))
    throw ConfigError(fmt::format("config field 'flow_head_init_scale' must be in [0, 1], is {}",
                                  flow_head_init_scale));
  if (val_interval < 0 || checkpoint_interval < 0)
    throw ConfigError("config fields 'val_interval' / 'checkpoint_interval' must be >= 0");
  if (keep_last < 1) throw ConfigError("config field 'keep_last' must be at least 1");
  if (loader_threads < 0 || loader_threads > 64)
    throw ConfigError("config field 'loader_threads' must be 0..64");
  check_augment(augment, "augment");
  if (!(alpha1 >= 0) || !(alpha2 >= 0))
    throw ConfigError("config fields 'alpha1' / 'alpha2' must be >= 0");
}

}  // namespace occ::train

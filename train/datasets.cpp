#include "train/datasets.h"

#include <fmt/format.h>

#include <filesystem>

#include "train/signals.h"

namespace occ::train {
namespace {

class Concat : public data::Dataset {
 public:
  explicit Concat(std::vector<std::shared_ptr<const data::Dataset>> parts)
      : parts_(std::move(parts)) {}
  size_t size() const override {
    size_t n = 0;
    for (auto& p : parts_) n += p->size();
    return n;
  }
  data::Sample get(size_t i) const override {
    for (auto& p : parts_) {
      if (i < p->size()) return p->get(i);
      i -= p->size();
    }
    throw std::out_of_range("dataset index out of range");
  }
  std::string name() const override {
    std::string n;
    for (auto& p : parts_) {
      if (!n.empty()) n += '+';
      n += p->name();
    }
    return n;
  }
  bool has_ground_truth() const override {
    for (auto& p : parts_)
      if (!p->has_ground_truth()) return false;
    return true;
  }

 private:
  std::vector<std::shared_ptr<const data::Dataset>> parts_;
};

class Prefix : public data::Dataset {
 public:
  Prefix(std::shared_ptr<const data::Dataset> d, size_t n)
      : d_(std::move(d)), n_(std::min(n, d_->size())) {}
  size_t size() const override { return n_; }
  data::Sample get(size_t i) const override { return d_->get(i); }
  std::string name() const override { return d_->name(); }
  bool has_ground_truth() const override { return d_->has_ground_truth(); }

 private:
  std::shared_ptr<const data::Dataset> d_;
  size_t n_;
};

}  // namespace

std::shared_ptr<const data::Dataset> open_dataset_ref(const DatasetRef& ref) {
  if (!std::filesystem::exists(ref.root))
    throw std::runtime_error(
        fmt::format("dataset '{}': root {} does not exist", ref.kind, ref.root));
  std::shared_ptr<const data::Dataset> d = data::open_dataset(ref.kind, ref.root, ref.split);
  if (d->size() == 0)
    throw std::runtime_error(
        fmt::format("dataset '{}' at {} (split '{}') has no pairs", ref.kind, ref.root, ref.split));
  if (ref.max_pairs > 0) d = std::make_shared<Prefix>(d, size_t(ref.max_pairs));
  return d;
}

std::shared_ptr<const data::Dataset> open_training_set(const std::vector<DatasetRef>& refs) {
  std::vector<std::shared_ptr<const data::Dataset>> parts;
  for (const auto& r : refs) parts.push_back(open_dataset_ref(r));
  if (parts.size() == 1) return parts[0];
  return std::make_shared<Concat>(std::move(parts));
}

data::LoaderConfig loader_config(const TrainConfig& cfg) {
  data::LoaderConfig lc;
  lc.batch = cfg.batch;
  lc.seed = cfg.seed;
  lc.threads = cfg.loader_threads;
  lc.augment.crop_h = cfg.crop_h;
  lc.augment.crop_w = cfg.crop_w;
  lc.augment.margin = cfg.margin;
  lc.augment.hflip_prob = cfg.augment.hflip ? 0.5 : 0.0;
  lc.augment.vflip_prob = cfg.augment.vflip ? 0.1 : 0.0;
  lc.augment.swap_prob = cfg.augment.swap ? 0.5 : 0.0;
  lc.augment.jitter.brightness = cfg.augment.brightness;
  lc.augment.jitter.contrast = cfg.augment.contrast;
  lc.augment.jitter.saturation = cfg.augment.saturation;
  lc.augment.jitter.hue = cfg.augment.hue;
  lc.augment.jitter.gamma = cfg.augment.gamma;
  lc.augment.jitter_enabled = cfg.augment.brightness > 0 || cfg.augment.contrast > 0 ||
                              cfg.augment.saturation > 0 || cfg.augment.hue > 0 ||
                              cfg.augment.gamma > 0;
  lc.skip_bad_samples = cfg.skip_bad_samples;
  // A stop signal ends a wait for a batch (a stuck read), not only the step loop.
  lc.interrupted = stop_requested;
  return lc;
}

}  // namespace occ::train

#include "train/adapter.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "engine/io/checkpoint.h"
#include "train/config_json.h"
#include "train/datasets.h"
#include "train/signals.h"

namespace occ::train {
namespace fs = std::filesystem;

namespace {

ModelTraining model_training(const net::CheckpointInfo& info, const fs::path& path) {
  ModelTraining t;
  auto r = info.metadata.find("refine");
  t.refine = r == info.metadata.end() || r->second != "false";  // FlowPredictor's default
  if (auto l = info.metadata.find("lambdas"); l != info.metadata.end()) {
    try {
      lambdas_from_json(nlohmann::json::parse(l->second), "lambdas.", t.lambdas);
    } catch (const std::exception& e) {
      throw std::invalid_argument(
          fmt::format("{}: metadata \"lambdas\" unreadable ({})", path.string(), e.what()));
    }
  }
  return t;
}

data::LoaderConfig adapt_loader(const TrainConfig& c) {
  data::LoaderConfig lc = loader_config(c);
  lc.threads = 1;  // one batch ahead is plenty: a step takes far longer than a load
  lc.queue_depth = 2;
  return lc;
}

}  // namespace

Adapter::Adapter(Context& ctx, StFile model, const fs::path& model_path,
                 std::shared_ptr<const data::Dataset> pairs, const AdaptConfig& cfg)
    : ctx_(ctx),
      model_(std::move(model)),
      model_path_(model_path),
      pairs_(std::move(pairs)),
      cfg_(cfg) {
  cfg_.validate();
  info_ = net::checkpoint_info(model_, model_path_);
  if (!pairs_ || pairs_->size() == 0)
    throw std::invalid_argument("adaptation needs at least one frame pair");
  // The crop from the first pair's size (the loader fixes one window size for all).
  const data::Sample first = pairs_->get(0);
  crop_ = adapt_crop(first.img1.w, first.img1.h, cfg_.max_crop_pixels);
  train_ = adapt_train_config(cfg_, info_.config, model_training(info_, model_path_), crop_);
  train_.validate();
}

const Graph& Adapter::graph() const {
  if (!step_) throw std::logic_error("Adapter::graph() before run()");
  return const_cast<StepGraph&>(*step_).graph();
}

AdaptResult Adapter::run(const AdaptOptions& opt) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  AdaptResult res;
  res.crop = crop_;
  loader_ = std::make_unique<data::Loader>(pairs_, adapt_loader(train_));
  const StageConfig& stage = train_.stages[0];
  step_ = std::make_unique<StepGraph>(ctx_, train_, stage, loader_->raw_h(), loader_->raw_w());
  load_into(model_, model_path_, step_->graph(), false);  // Adam starts afresh

  const EarlyStop& es = cfg_.early_stop;
  double window_sum = 0, best = std::numeric_limits<double>::infinity();
  int in_window = 0, stale = 0, bad = 0, finite_steps = 0;
  double loss_sum = 0, photo_sum = 0, census_sum = 0;
  std::vector<float> losses;  // of the finite steps
  for (int k = 0; k < cfg_.steps; ++k) {
    if (stop_requested()) {
      res.interrupted = true;
      res.signal = stop_signal();
      break;
    }
    data::TrainBatch batch;
    try {
      batch = loader_->next();
    } catch (const data::LoaderInterrupted&) {
      res.interrupted = true;
      res.signal = stop_signal();
      break;
    }
    step_->upload(batch);
    StepResult r = step_->run(stage.lr_at(k));
    if (k + 1 == opt.inject_nonfinite_at) {
      r.finite = false;
      r.total = std::numeric_limits<float>::quiet_NaN();
    }
    res.steps = k + 1;
    if (opt.on_step) opt.on_step(k + 1, r);
    if (!r.finite || !std::isfinite(r.total)) {
      if (++bad >= cfg_.max_bad_steps)
        throw AdaptDiverged(fmt::format(
            "adaptation step {} of {} gave a non-finite loss or gradient{}; adaptation stopped "
            "and nothing was written (lower the adaptation's learning rate, now {:g})",
            k + 1, cfg_.steps, bad > 1 ? fmt::format(" ({} in a row)", bad) : std::string(),
            cfg_.lr));
      continue;
    }
    bad = 0;
    loss_sum += r.total;
    photo_sum += r.photo;
    census_sum += r.census;
    ++finite_steps;
    losses.push_back(r.total);
    window_sum += r.total;
    if (++in_window < es.window) continue;
    const double mean = window_sum / in_window;
    window_sum = 0;
    in_window = 0;
    if (mean < best * (1.0 - es.min_fall)) {
      best = mean;
      stale = 0;
    } else if (es.enabled && ++stale >= es.patience) {
      res.early_stopped = true;
      break;
    }
  }
  // The loss before and after: means of the first and the last window (of halves, if the
  // run is shorter than two windows).
  const size_t w = std::min(size_t(es.window), std::max<size_t>(1, losses.size() / 2));
  if (!losses.empty()) {
    double a = 0, b = 0;
    for (size_t i = 0; i < w; ++i) {
      a += losses[i];
      b += losses[losses.size() - 1 - i];
    }
    res.first_loss = float(a / double(w));
    res.last_loss = float(b / double(w));
  }
  if (finite_steps) {
    res.mean_loss = loss_sum / finite_steps;
    res.mean_photo = photo_sum / finite_steps;
    res.mean_census = census_sum / finite_steps;
  }
  res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return res;
}

void Adapter::save(const fs::path& path, int steps_run) const {
  std::map<std::string, std::string> meta;
  for (const char* key : {"preset", "stage", "rng"})
    if (auto it = info_.metadata.find(key); it != info_.metadata.end()) meta[key] = it->second;
  meta["step"] = std::to_string(info_.step);
  meta["refine"] = refine() ? "true" : "false";
  meta["adapted_from"] = model_path_.filename().string();
  meta["adapt_steps"] = std::to_string(steps_run);
  meta["adapt_config"] = cfg_.to_json().dump();
  meta["lambdas"] = lambdas_to_json(lambdas()).dump();  // what it was adapted with
  net::save_model_checkpoint(path, const_cast<Graph&>(graph()), info_.config, meta, false);
}

}  // namespace occ::train

#include "train/trainer.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <set>

#include "data/loader.h"
#include "engine/io/safetensors.h"
#include "engine/runtime/error.h"
#include "engine/runtime/transfer.h"
#include "net/model_checkpoint.h"
#include "train/checkpoints.h"
#include "train/datasets.h"
#include "train/run_log.h"
#include "train/signals.h"
#include "train/step_dump.h"
#include "train/step_graph.h"
#include "train/validator.h"

namespace occ::train {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// The out-of-frame fraction above which a run is warned of the degenerate minimum.
constexpr float kOutOfFrameWarning = 0.5f;

std::string duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  int t = int(s + 0.5);
  if (t >= 3600) return fmt::format("{}h{:02d}m", t / 3600, t / 60 % 60);
  if (t >= 60) return fmt::format("{}m{:02d}s", t / 60, t % 60);
  return fmt::format("{}s", t);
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
  lc.skip_bad_samples = cfg.skip_bad_samples;
  // A stop signal ends a wait for a batch (a stuck read), not only the step loop.
  lc.interrupted = stop_requested;
  lc.augment.jitter_enabled = cfg.augment.brightness > 0 || cfg.augment.contrast > 0 ||
                              cfg.augment.saturation > 0 || cfg.augment.hue > 0 ||
                              cfg.augment.gamma > 0;
  return lc;
}

std::map<std::string, std::string> checkpoint_meta(const TrainConfig& cfg, int step,
                                                   int stage_index) {
  return {{"step", std::to_string(step)},
          {"stage", cfg.stages[stage_index].name},
          {"stage_index", std::to_string(stage_index)},
          {"rng", fmt::format("loader seed {} batch {}", cfg.seed, step)},
          {"train_config", cfg.to_json().dump()}};
}

// Best effort: the log may be what failed.
void log_error(RunLog& log, int step, const std::string& what) {
  try {
    log.write({{"type", "error"}, {"step", step}, {"message", what}});
  } catch (const std::exception&) {
  }
}

}  // namespace

TrainSummary run_training(const TrainConfig& cfg, const TrainOptions& opt) {
  cfg.validate();
  // From the start: SIGTERM during start-up (device, datasets, pipelines) then ends the run
  // at its first step boundary with exit 128 + signal, instead of killing it mid-write.
  install_stop_handlers();
  TrainSummary sum;
  {
    std::error_code ec;
    fs::create_directories(cfg.out_dir, ec);
    if (ec)
      throw std::runtime_error(
          fmt::format("{}: cannot create the output folder: {}", cfg.out_dir, ec.message()));
  }
  CheckpointFolder ckpts(fs::path(cfg.out_dir) / "checkpoints", cfg.keep_last);
  sum.log = fs::path(cfg.out_dir) / "log.jsonl";

  int start = 0;
  std::optional<net::CheckpointInfo> resume_info;
  std::optional<StFile> resume_file;
  if (opt.resume) {
    if (!fs::exists(ckpts.last()))
      throw std::runtime_error(fmt::format("--resume: no checkpoint at {}", ckpts.last().string()));
    // Read once, checked before the device and the graphs (seconds), loaded after them.
    resume_file = read_safetensors(ckpts.last());
    resume_info = net::checkpoint_info(*resume_file, ckpts.last());
    require_training_state(*resume_file, ckpts.last());
    if (resume_info->config.to_json() != cfg.model.to_json())
      throw std::runtime_error(
          fmt::format("--resume: {} holds a different model configuration", ckpts.last().string()));
    if (resume_info->step > cfg.total_steps())
      throw std::runtime_error(fmt::format(
          "--resume: {} is at step {}, past the configured {} steps (raise the stages' steps to "
          "train on)",
          ckpts.last().string(), resume_info->step, cfg.total_steps()));
    start = int(resume_info->step);
    sum.last_checkpoint = ckpts.last();
  }
  // Written atomically, so an unwritable folder fails here, before any work.
  write_file_atomic(fs::path(cfg.out_dir) / "config.json", cfg.to_json().dump(2) + "\n");
  RunLog log(sum.log, opt.resume);

  ContextOptions co;
  co.device = cfg.device;
  Context ctx(co);
  auto train_set = open_training_set(cfg.train);
  std::shared_ptr<const data::Dataset> val_set;
  if (!cfg.val.kind.empty()) val_set = open_dataset_ref(cfg.val);
  data::Loader loader(train_set, loader_config(cfg), uint64_t(start));
  std::unique_ptr<Validator> validator;
  if (val_set)
    validator = std::make_unique<Validator>(ctx, cfg.model, val_set, cfg.alpha1, cfg.alpha2);
  if (stop_requested()) {
    // A signal during start-up: nothing new to save, so stop before building the graphs.
    sum.interrupted = true;
    sum.signal = stop_signal();
    sum.steps_done = start;
    log.write({{"type", "stop"}, {"step", start}, {"signal", sum.signal}});
    if (!opt.quiet)
      fmt::print(stderr,
                 "occflow: stopped at step {} (signal) during start-up; resume with --resume\n",
                 start);
    return sum;
  }

  const int total = cfg.total_steps();
  double best = 1e300;
  int bad_in_row = 0, done_here = 0;
  bool dumped = false;
  const bool tty = isatty(2) && !opt.quiet;
  std::unique_ptr<StepGraph> prev;
  if (!opt.quiet)
    fmt::print(stderr, "occflow: training {} on {} ({} pairs), {} steps, output {}\n",
               cfg.model.preset, train_set->name(), train_set->size(), total, cfg.out_dir);
  log.write({{"type", "start"},
             {"step", start},
             {"total_steps", total},
             {"device", ctx.info().name},
             {"train_pairs", train_set->size()},
             {"resume", opt.resume}});

  int global = start;
  int stage_begin = 0;
  int last_saved = opt.resume ? start : -1;  // the step of the newest checkpoint on disk
  std::set<std::string> reported_bad;
  for (size_t si = 0; si < cfg.stages.size(); ++si) {
    const StageConfig& stage = cfg.stages[si];
    const int stage_end = stage_begin + stage.steps;
    if (global >= stage_end) {
      stage_begin = stage_end;
      continue;
    }
    auto sg = std::make_unique<StepGraph>(ctx, cfg, stage, loader.raw_h(), loader.raw_w());
    if (prev) {
      copy_training_state(prev->graph(), sg->graph());
    } else if (resume_info) {
      load_into(*resume_file, ckpts.last(), sg->graph(), true);
      resume_file.reset();  // the host copy is no longer needed
    } else {
      sg->model().initialize(sg->graph(), cfg.seed);
    }
    log.write({{"type", "stage"},
               {"step", global},
               {"stage", stage.name},
               {"lr", stage.lr},
               {"refine", stage.refine},
               {"bdw", stage.bdw},
               {"exclude_occlusion", stage.exclude_occlusion},
               {"inpainting", stage.inpainting}});
    auto save = [&](int step) {
      if (step == last_saved) return;
      net::save_model_checkpoint(ckpts.step_path(step), sg->graph(), cfg.model,
                                 checkpoint_meta(cfg, step, int(si)));
      ckpts.committed(step);
      last_saved = step;
      sum.last_checkpoint = ckpts.last();
      log.write({{"type", "checkpoint"}, {"step", step}, {"path", ckpts.step_path(step).string()}});
    };
    auto t_stage = Clock::now();
    int stage_steps_run = 0;
    bool warned_out_of_frame = false;
    try {
      while (global < stage_end) {
        if (stop_requested() || (opt.stop_after >= 0 && done_here >= opt.stop_after)) {
          save(global);  // nothing new when no step ran since the last checkpoint
          sum.interrupted = true;
          sum.signal = stop_signal();
          sum.steps_done = global;
          log.write({{"type", "stop"}, {"step", global}, {"signal", sum.signal}});
          if (!opt.quiet)
            fmt::print(stderr, "\noccflow: stopped at step {} ({}); resume with --resume\n", global,
                       sum.signal ? "signal" : "step limit");
          return sum;
        }
        data::TrainBatch batch;
        try {
          batch = loader.next();
        } catch (const data::LoaderInterrupted&) {
          continue;  // the stop request is handled at the top of the loop
        }
        for (const auto& bad : batch.skipped) {
          log.write({{"type", "bad_sample"}, {"step", global}, {"sample", bad}});
          if (reported_bad.insert(bad).second)
            fmt::print(stderr, "\noccflow: warning: skipped a sample that cannot be read: {}\n",
                       bad);
        }
        sg->upload(batch);
        bool dump_now =
            !opt.dump_step_file.empty() && !dumped && (opt.dump_at < 0 || opt.dump_at == global);
        if (dump_now)
          net::save_model_checkpoint(dump_checkpoint_path(opt.dump_step_file), sg->graph(),
                                     cfg.model, checkpoint_meta(cfg, global, int(si)));
        const float lr = stage.lr_at(global - stage_begin);
        if (global == opt.inject_device_lost_at)
          throw VulkanError(VK_ERROR_DEVICE_LOST,
                            "vkQueueSubmit (injected by --inject-fault, a test hook)");
        StepResult r = sg->run(lr);
        if (dump_now) {
          write_step_dump(opt.dump_step_file, *sg, batch, cfg, stage, global);
          dumped = true;
          if (!opt.quiet) fmt::print(stderr, "\noccflow: wrote step dump {}\n", opt.dump_step_file);
        }
        ++global;
        ++done_here;
        ++stage_steps_run;
        if (!r.finite) {
          ++bad_in_row;
          log.write(
              {{"type", "skip"}, {"step", global}, {"reason", "non-finite loss or gradient"}});
          fmt::print(
              stderr,
              "\noccflow: warning: step {} has a non-finite loss or gradient; update skipped\n",
              global);
          if (bad_in_row >= cfg.max_bad_steps)
            throw std::runtime_error(fmt::format(
                "{} non-finite steps in a row (at step {}); stopping. The last good checkpoint is "
                "{}",
                bad_in_row, global,
                sum.last_checkpoint.empty() ? "(none yet)" : sum.last_checkpoint.string()));
          continue;
        }
        bad_in_row = 0;
        double elapsed = std::chrono::duration<double>(Clock::now() - t_stage).count();
        double rate = stage_steps_run / std::max(elapsed, 1e-9);
        if (global % cfg.log_interval == 0 || global == stage_end) {
          log.write(
              {{"type", "train"},
               {"step", global},
               {"stage", stage.name},
               {"lr", lr},
               {"loss", r.total},
               {"photo", r.photo},
               {"census", r.census},
               {"census_weighted", r.census * stage.lambdas.census},
               {"inpaint", stage.inpainting ? nlohmann::json(r.inpaint) : nlohmann::json(nullptr)},
               {"smooth", r.smooth},
               {"smooth_weighted", r.smooth * stage.lambdas.smooth},
               {"out_of_frame",
                r.out_of_frame >= 0 ? nlohmann::json(r.out_of_frame) : nlohmann::json(nullptr)},
               {"grad_norm", r.grad_norm},
               {"steps_per_s", rate}});
          // Most sample positions off the raw frame: the degenerate minimum where the
          // normalised photometric and census terms vanish (docs/TRAINING.md). Said once
          // each time the run enters it.
          const bool degenerate = r.out_of_frame > kOutOfFrameWarning;
          if (degenerate && !warned_out_of_frame)
            fmt::print(stderr,
                       "\noccflow: warning: step {}: {:.0f}% of the warped pixels sample outside "
                       "the raw frame; the photometric and census terms are losing their support "
                       "(the degenerate minimum of docs/TRAINING.md; lower the learning rate or "
                       "raise the smoothness weight)\n",
                       global, 100.0 * r.out_of_frame);
          warned_out_of_frame = degenerate;
        }
        if (!opt.quiet && (tty || global % cfg.log_interval == 0 || global == stage_end)) {
          double eta = (total - global) / std::max(rate, 1e-9);
          fmt::print(stderr,
                     "{}{} [{:>6}/{}] {:.2f} step/s ETA {} loss {:.4f} (photo {:.4f} census {:.3f} "
                     "smooth {:.4f}{}){}",
                     tty ? "\r" : "", stage.name, global, total, rate, duration(eta), r.total,
                     r.photo, r.census, r.smooth,
                     stage.inpainting ? fmt::format(" inpaint {:.4f}", r.inpaint) : std::string(),
                     tty ? "   " : "\n");
        }
        bool saved = false;
        if (validator && cfg.val_interval > 0 &&
            (global % cfg.val_interval == 0 || global == total)) {
          ValidationResult v = validator->run(sg->graph(), stage.refine);
          sum.last_epe = v.metrics.epe;
          sum.zero_epe = v.zero.epe;
          sum.last_epe_noc = v.metrics.has_occ ? v.metrics.epe_noc : -1;
          sum.last_epe_occ = v.metrics.has_occ ? v.metrics.epe_occ : -1;
          nlohmann::json rec = {{"type", "val"},          {"step", global},
                                {"pairs", v.pairs},       {"epe", v.metrics.epe},
                                {"zero_epe", v.zero.epe}, {"seconds", v.seconds}};
          if (v.metrics.has_occ) {
            rec["epe_noc"] = v.metrics.epe_noc;
            rec["epe_occ"] = v.metrics.epe_occ;
          }
          log.write(rec);
          if (!opt.quiet)
            fmt::print(
                stderr, "{}occflow: validation at step {}: EPE {:.3f} (zero flow {:.3f}){}\n",
                tty ? "\n" : "", global, v.metrics.epe, v.zero.epe,
                v.metrics.has_occ
                    ? fmt::format(", noc {:.3f}, occ {:.3f}", v.metrics.epe_noc, v.metrics.epe_occ)
                    : std::string());
          if (v.metrics.epe < best) {
            best = v.metrics.epe;
            sum.best_epe = best;
            save(global);
            saved = true;
            ckpts.mark_best(global);
            sum.best_checkpoint = ckpts.best();
          }
        }
        if (!saved && ((cfg.checkpoint_interval > 0 && global % cfg.checkpoint_interval == 0) ||
                       global == stage_end))
          save(global);
      }
    } catch (const VulkanError& e) {
      // The device's state is unknown: keep the last checkpoint rather than save from it.
      throw std::runtime_error(
          fmt::format("{} (at step {}). The last good checkpoint is {}", e.what(), global,
                      sum.last_checkpoint.empty() ? "(none yet)" : sum.last_checkpoint.string()));
    } catch (const std::exception& e) {
      // A bad sample, an unreadable validation pair, a failed write: the steps since the
      // last checkpoint are saved before the error ends the run (the weights are those of
      // the last completed step).
      std::string kept;
      try {
        save(global);
        kept = fmt::format("saved the checkpoint of step {} ({}); fix the cause and --resume",
                           global, ckpts.last().string());
      } catch (const std::exception& e2) {
        kept =
            fmt::format("could not save a checkpoint ({}); the last good one is {}", e2.what(),
                        sum.last_checkpoint.empty() ? "(none yet)" : sum.last_checkpoint.string());
      }
      log_error(log, global, e.what());
      throw std::runtime_error(fmt::format("{} (at step {}). occflow {}", e.what(), global, kept));
    }
    stage_begin = stage_end;
    prev = std::move(sg);
  }
  if (tty) fmt::print(stderr, "\n");
  sum.steps_done = global;
  log.write({{"type", "end"}, {"step", global}, {"best_epe", sum.best_epe}});
  return sum;
}

}  // namespace occ::train

#include "train/trainer.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <set>
#include <thread>

#include "data/loader.h"
#include "dist/agreement.h"
#include "engine/io/safetensors.h"
#include "engine/runtime/error.h"
#include "engine/runtime/transfer.h"
#include "net/model_checkpoint.h"
#include "train/checkpoints.h"
#include "train/config_json.h"
#include "train/datasets.h"
#include "train/ranks.h"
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

data::LoaderConfig loader_config(const TrainConfig& cfg, const dist::Communicator& comm) {
  data::LoaderConfig lc = loader_config(cfg);
  lc.shard = comm.rank();
  lc.shards = comm.size();
  return lc;
}

std::map<std::string, std::string> checkpoint_meta(const TrainConfig& cfg, int step,
                                                   int stage_index) {
  // Whether the refinement block has been trained yet: inference runs it only then
  // (net::FlowPredictor reads "refine"), so a stage-1 model is not read through the
  // block's untrained initial weights.
  bool refine = false;
  for (int i = 0; i <= stage_index; ++i) refine = refine || cfg.stages[size_t(i)].refine;
  return {{"step", std::to_string(step)},
          {"stage", cfg.stages[stage_index].name},
          {"refine", refine ? "true" : "false"},
          {"stage_index", std::to_string(stage_index)},
          // The objective it was trained with, which test-time adaptation goes on with.
          {"lambdas", lambdas_to_json(cfg.stages[stage_index].lambdas).dump()},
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
  std::unique_ptr<dist::Communicator> own;
  dist::Communicator& comm = opt.comm ? *opt.comm : *(own = dist::make_single_process());
  const bool root = comm.is_root();       // writes the output folder and prints
  const bool quiet = opt.quiet || !root;  // the other ranks print only their errors
  comm.set_stop_probe(stop_requested);
  TrainSummary sum;
  sum.log = fs::path(cfg.out_dir) / "log.jsonl";
  on_every_rank(comm, [&] {
    if (const std::string e = config_mismatch(comm, cfg); !e.empty()) throw std::runtime_error(e);
    if (comm.distributed() && cfg.batch % comm.size() != 0)
      throw std::runtime_error(fmt::format(
          "the batch of {} does not split evenly over {} ranks (set a batch that {} divides)",
          cfg.batch, comm.size(), comm.size()));
    if (comm.distributed() && !opt.dump_step_file.empty())
      throw std::runtime_error("--dump-step runs on one process (not under mpirun -np > 1)");
  });

  // Rank 0: the output folder, the resume checkpoint, the log.
  std::optional<CheckpointFolder> ckpts;
  std::optional<RunLog> log;
  int start = 0;
  std::optional<net::CheckpointInfo> resume_info;
  std::optional<StFile> resume_file;
  std::optional<StFile> init_file;  // config.init_weights, when not resuming
  on_every_rank(comm, [&] {
    if (!root) return;
    std::error_code ec;
    fs::create_directories(cfg.out_dir, ec);
    if (ec)
      throw std::runtime_error(
          fmt::format("{}: cannot create the output folder: {}", cfg.out_dir, ec.message()));
    ckpts.emplace(fs::path(cfg.out_dir) / "checkpoints", cfg.keep_last);
    if (opt.resume) {
      if (!fs::exists(ckpts->last()))
        throw std::runtime_error(
            fmt::format("--resume: no checkpoint at {}", ckpts->last().string()));
      // Read once, checked before the device and the graphs (seconds), loaded after them.
      resume_file = read_safetensors(ckpts->last());
      resume_info = net::checkpoint_info(*resume_file, ckpts->last());
      require_training_state(*resume_file, ckpts->last());
      if (resume_info->config.to_json() != cfg.model.to_json())
        throw std::runtime_error(fmt::format("--resume: {} holds a different model configuration",
                                             ckpts->last().string()));
      if (resume_info->step > cfg.total_steps())
        throw std::runtime_error(fmt::format(
            "--resume: {} is at step {}, past the configured {} steps (raise the stages' steps "
            "to train on)",
            ckpts->last().string(), resume_info->step, cfg.total_steps()));
      start = int(resume_info->step);
      sum.last_checkpoint = ckpts->last();
    } else if (!cfg.init_weights.empty()) {
      // Read and checked before the device, like a resume checkpoint.
      init_file = read_safetensors(cfg.init_weights);
      const net::CheckpointInfo info = net::checkpoint_info(*init_file, cfg.init_weights);
      if (info.config.to_json() != cfg.model.to_json())
        throw std::runtime_error(fmt::format(
            "init_weights: {} holds a different model configuration than the config's 'model'",
            cfg.init_weights));
    }
    // Written atomically, so an unwritable folder fails here, before any work.
    write_file_atomic(fs::path(cfg.out_dir) / "config.json", cfg.to_json().dump(2) + "\n");
    log.emplace(sum.log, opt.resume);
  });
  comm.broadcast(&start, sizeof start);
  auto log_write = [&](const nlohmann::json& rec) {
    if (log) log->write(rec);
  };
  if (root && comm.distributed() && !quiet)
    if (const std::string w = stop_timeout_warning(); !w.empty())
      fmt::print(stderr, "occflow: warning: {}\n", w);

  std::unique_ptr<Context> ctx;
  std::shared_ptr<const data::Dataset> train_set;
  std::unique_ptr<data::Loader> loader;
  size_t loader_stage = cfg.stage_at(start);  // the stage whose sets the loader draws from
  std::unique_ptr<Validator> validator;
  on_every_rank(comm, [&] {
    if (comm.distributed()) share_cores(comm);
    ContextOptions co;
    co.device = device_for_rank(cfg.device, comm);
    co.quiet = !root;
    ctx = std::make_unique<Context>(co);
    train_set = open_training_set(cfg.train_of(loader_stage));
    loader = std::make_unique<data::Loader>(train_set, loader_config(cfg, comm), uint64_t(start));
    if (root && !cfg.val.kind.empty())
      validator = std::make_unique<Validator>(*ctx, cfg.model, open_dataset_ref(cfg.val),
                                              cfg.alpha1, cfg.alpha2);
  });
  const std::vector<std::string> devices = comm.all_gather(ctx->info().name);
  if (comm.distributed() && !quiet) {
    std::string list;
    for (size_t r = 0; r < devices.size(); ++r)
      list += fmt::format("{}rank {}: {}", r ? ", " : "", r, devices[r]);
    fmt::print(stderr, "occflow: {} ranks; {}\n", comm.size(), list);
  }
  {
    const double mine = stop_requested() ? 1.0 : 0.0;
    bool any = false;
    for (double v : comm.all_gather(std::span<const double>(&mine, 1))) any = any || v > 0;
    if (any) {
      // A signal during start-up: nothing new to save, so stop before building the graphs.
      sum.interrupted = true;
      sum.signal = stop_signal() ? stop_signal() : SIGTERM;
      sum.steps_done = start;
      log_write({{"type", "stop"}, {"step", start}, {"signal", sum.signal}});
      if (!quiet)
        fmt::print(stderr,
                   "occflow: stopped at step {} (signal) during start-up; resume with --resume\n",
                   start);
      return sum;
    }
  }

  const int total = cfg.total_steps();
  double best = 1e300;
  int bad_in_row = 0, done_here = 0;
  bool dumped = false;
  const bool tty = isatty(2) && !quiet;
  std::unique_ptr<StepGraph> prev;
  if (!quiet)
    fmt::print(stderr, "occflow: training {} on {} ({} pairs), {} steps{}, output {}\n",
               cfg.model.preset, train_set->name(), train_set->size(), total,
               comm.distributed() ? fmt::format(" on {} ranks", comm.size()) : std::string(),
               cfg.out_dir);
  if (!quiet && !comm.distributed())
    if (const std::string h =
            rank_layout_hint(ctx->info().type, cfg.batch, std::thread::hardware_concurrency());
        !h.empty())
      fmt::print(stderr, "occflow: note: {}\n", h);
  nlohmann::json start_rec = {{"type", "start"},
                              {"step", start},
                              {"total_steps", total},
                              {"device", ctx->info().name},
                              {"train_pairs", train_set->size()},
                              {"resume", opt.resume}};
  if (comm.distributed()) {
    start_rec["ranks"] = comm.size();
    start_rec["devices"] = devices;
  }
  log_write(start_rec);

  int global = start;
  int stage_begin = 0;
  int last_saved = opt.resume ? start : -1;  // the step of the newest checkpoint on disk
  std::set<std::string> reported_bad;
  // Seconds of the last step (or validation): how long a stopping rank waits for the others.
  double recent_step = 0;
  for (size_t si = 0; si < cfg.stages.size(); ++si) {
    const StageConfig& stage = cfg.stages[si];
    const int stage_end = stage_begin + stage.steps;
    if (global >= stage_end) {
      stage_begin = stage_end;
      continue;
    }
    std::unique_ptr<StepGraph> sg;
    // A stage on other sets than the last one's: a loader of its own from its first step.
    const bool new_sets = cfg.train_of(si) != cfg.train_of(loader_stage);
    loader_stage = si;
    on_every_rank(comm, [&] {
      if (new_sets) {
        loader.reset();
        train_set = open_training_set(cfg.train_of(si));
        loader =
            std::make_unique<data::Loader>(train_set, loader_config(cfg, comm), uint64_t(global));
        if (root && !quiet)
          fmt::print(stderr, "\noccflow: stage {} trains on {} ({} pairs)\n", stage.name,
                     train_set->name(), train_set->size());
      }
      sg = std::make_unique<StepGraph>(*ctx, cfg, stage, loader->raw_h(), loader->raw_w(), &comm);
      if (prev) {
        copy_training_state(prev->graph(), sg->graph());
      } else if (resume_info) {
        load_into(*resume_file, ckpts->last(), sg->graph(), true);
        resume_file.reset();  // the host copy is no longer needed
      } else if (init_file) {
        load_into(*init_file, cfg.init_weights, sg->graph(), false);  // Adam starts afresh
        init_file.reset();
      } else {
        sg->model().initialize(sg->graph(), cfg.seed, cfg.flow_head_init_scale);
      }
    });
    if (!prev) broadcast_training_state(comm, sg->graph());  // rank 0's weights for all
    log_write({{"type", "stage"},
               {"step", global},
               {"stage", stage.name},
               {"lr", stage.lr},
               {"refine", stage.refine},
               {"bdw", stage.bdw},
               {"exclude_occlusion", stage.exclude_occlusion},
               {"inpainting", stage.inpainting}});
    auto save = [&](int step) {
      if (step == last_saved) return;
      last_saved = step;
      if (!root) return;
      net::save_model_checkpoint(ckpts->step_path(step), sg->graph(), cfg.model,
                                 checkpoint_meta(cfg, step, int(si)));
      ckpts->committed(step);
      sum.last_checkpoint = ckpts->last();
      log_write(
          {{"type", "checkpoint"}, {"step", step}, {"path", ckpts->step_path(step).string()}});
    };
    auto t_stage = Clock::now();
    int stage_steps_run = 0;
    bool warned_out_of_frame = false;
    try {
      while (global < stage_end) {
        // This rank's part of the batch (or why it has none), then what all ranks decide.
        data::TrainBatch batch;
        bool have_batch = false;
        std::string load_error;
        const bool limit = opt.stop_after >= 0 && done_here >= opt.stop_after;
        if (!limit && !stop_requested()) {
          try {
            batch = loader->next();
            have_batch = true;
          } catch (const data::LoaderInterrupted&) {
            // the stop request is handled below
          } catch (const std::exception& e) {
            if (!comm.distributed()) throw;
            load_error = e.what();
          }
        }
        comm.set_grace_seconds(5 + 3 * recent_step);
        StepControl ctl =
            exchange_control(comm, limit || stop_requested(), stop_signal(), load_error);
        if (!ctl.errors.empty()) throw dist::RankFailure(ctl.errors);
        if (ctl.stop || !have_batch) {
          save(global);  // nothing new when no step ran since the last checkpoint
          sum.interrupted = true;
          sum.signal = ctl.signal;
          sum.steps_done = global;
          log_write({{"type", "stop"}, {"step", global}, {"signal", sum.signal}});
          if (!quiet)
            fmt::print(stderr, "\noccflow: stopped at step {} ({}); resume with --resume\n", global,
                       sum.signal ? "signal" : "step limit");
          return sum;
        }
        for (const auto& bad : batch.skipped) {
          log_write({{"type", "bad_sample"}, {"step", global}, {"sample", bad}});
          if (reported_bad.insert(bad).second)
            fmt::print(stderr, "\noccflow: warning: {}skipped a sample that cannot be read: {}\n",
                       comm.distributed() ? fmt::format("rank {}: ", comm.rank()) : std::string(),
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
        const auto t_step = Clock::now();
        StepResult r = sg->run(lr);
        recent_step = std::chrono::duration<double>(Clock::now() - t_step).count();
        if (dump_now) {
          write_step_dump(opt.dump_step_file, *sg, batch, cfg, stage, global);
          dumped = true;
          if (!quiet) fmt::print(stderr, "\noccflow: wrote step dump {}\n", opt.dump_step_file);
        }
        ++global;
        ++done_here;
        ++stage_steps_run;
        if (!r.finite) {
          ++bad_in_row;
          log_write(
              {{"type", "skip"}, {"step", global}, {"reason", "non-finite loss or gradient"}});
          if (!quiet)
            fmt::print(
                stderr,
                "\noccflow: warning: step {} has a non-finite loss or gradient; update skipped\n",
                global);
          if (bad_in_row >= cfg.max_bad_steps) {
            const std::string msg = fmt::format(
                "{} non-finite steps in a row (at step {}); stopping. The last good checkpoint is "
                "{}",
                bad_in_row, global,
                sum.last_checkpoint.empty() ? "(none yet)" : sum.last_checkpoint.string());
            // Every rank saw the same global loss and gradients: they all stop here.
            if (comm.distributed()) throw dist::RankFailure(msg);
            throw std::runtime_error(msg);
          }
          continue;
        }
        bad_in_row = 0;
        double elapsed = std::chrono::duration<double>(Clock::now() - t_stage).count();
        double rate = stage_steps_run / std::max(elapsed, 1e-9);
        if (global % cfg.log_interval == 0 || global == stage_end) {
          nlohmann::json rec = {
              {"type", "train"},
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
              {"steps_per_s", rate}};
          if (stage.lambdas.multiscale > 0) rec["multiscale"] = r.multiscale;
          if (comm.distributed()) {
            rec["comm_ms"] = r.comm_ms;
            rec["comm_bytes"] = r.comm_bytes;
          }
          log_write(rec);
          // Most sample positions off the raw frame: the degenerate minimum where the
          // normalised photometric and census terms vanish (docs/TRAINING.md). Said once
          // each time the run enters it.
          const bool degenerate = r.out_of_frame > kOutOfFrameWarning;
          if (degenerate && !warned_out_of_frame && !quiet)
            fmt::print(stderr,
                       "\noccflow: warning: step {}: {:.0f}% of the warped pixels sample outside "
                       "the raw frame; the photometric and census terms are losing their support "
                       "(the degenerate minimum of docs/TRAINING.md; lower the learning rate or "
                       "raise the smoothness weight)\n",
                       global, 100.0 * r.out_of_frame);
          warned_out_of_frame = degenerate;
        }
        if (!quiet && (tty || global % cfg.log_interval == 0 || global == stage_end)) {
          double eta = (total - global) / std::max(rate, 1e-9);
          fmt::print(stderr,
                     "{}{} [{:>6}/{}] {:.2f} step/s ETA {} loss {:.4f} (photo {:.4f} census {:.3f} "
                     "smooth {:.4f}{}{}){}",
                     tty ? "\r" : "", stage.name, global, total, rate, duration(eta), r.total,
                     r.photo, r.census, r.smooth,
                     stage.inpainting ? fmt::format(" inpaint {:.4f}", r.inpaint) : std::string(),
                     stage.lambdas.multiscale > 0 ? fmt::format(" multiscale {:.4f}", r.multiscale)
                                                  : std::string(),
                     tty ? "   " : "\n");
        }
        bool saved = false;
        const bool val_step = !cfg.val.kind.empty() && cfg.val_interval > 0 &&
                              (global % cfg.val_interval == 0 || global == total);
        if (validator && val_step) {
          ValidationResult v = validator->run(sg->graph(), stage.refine);
          recent_step = std::max(recent_step, v.seconds);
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
          if (v.metrics.has_oof) {
            rec["epe_oof"] = v.metrics.n_oof ? nlohmann::json(v.metrics.epe_oof) : nullptr;
            rec["epe_occ_in"] = v.metrics.has_occ && v.metrics.n_occ_in
                                    ? nlohmann::json(v.metrics.epe_occ_in)
                                    : nullptr;
          }
          log_write(rec);
          if (!quiet)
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
            ckpts->mark_best(global);
            sum.best_checkpoint = ckpts->best();
          }
        }
        // Validation runs on rank 0 only; the others must not count its save as theirs.
        if (comm.distributed() && val_step) {
          int s = saved ? 1 : 0;
          comm.broadcast(&s, sizeof s);
          saved = s != 0;
          if (saved) last_saved = global;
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
      // A bad sample, an unreadable validation pair, a failed write, a rank that failed or
      // stopped answering: the steps since the last checkpoint are saved before the error
      // ends the run (the weights are those of the last completed step: a step that was cut
      // short has not run its update).
      std::string kept;
      try {
        if (root) {
          save(global);
          kept = fmt::format("saved the checkpoint of step {} ({}); fix the cause and --resume",
                             global, ckpts->last().string());
        }
      } catch (const std::exception& e2) {
        kept =
            fmt::format("could not save a checkpoint ({}); the last good one is {}", e2.what(),
                        sum.last_checkpoint.empty() ? "(none yet)" : sum.last_checkpoint.string());
      }
      if (log) log_error(*log, global, e.what());
      const std::string msg =
          kept.empty() ? fmt::format("{} (at step {})", e.what(), global)
                       : fmt::format("{} (at step {}). occflow {}", e.what(), global, kept);
      if (dynamic_cast<const dist::RankFailure*>(&e)) throw dist::RankFailure(msg);
      if (dynamic_cast<const dist::PeerTimeout*>(&e)) throw dist::PeerTimeout(msg);
      throw std::runtime_error(msg);
    }
    stage_begin = stage_end;
    prev = std::move(sg);
  }
  if (tty) fmt::print(stderr, "\n");
  sum.steps_done = global;
  log_write({{"type", "end"}, {"step", global}, {"best_epe", sum.best_epe}});
  return sum;
}

}  // namespace occ::train

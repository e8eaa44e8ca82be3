// occflow demo: the README's main job. On a fresh machine with no arguments it generates a
// synthetic training set and a held-out validation set, trains a narrow model of `lite`'s
// layout (docs/TRAINING.md, "The demo's recipe"), prints the held-out EPE beside zero flow,
// Farneback and DIS on the same pairs, and writes the checkpoint, log, plots and
// colour-coded panels under the output folder.
#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "data/classical.h"
#include "data/dataset.h"
#include "data/evaluation.h"
#include "data/metrics.h"
#include "data/synth/generator.h"
#include "engine/runtime/context.h"
#include "engine/runtime/lavapipe_width.h"
#include "net/model_checkpoint.h"
#include "tools/commands.h"
#include "train/plot.h"
#include "train/trainer.h"
#include "train/validator.h"
#include "viz/render.h"

namespace {

// The synthetic scenes (data/synth/generator.h): finer textures than the generator's
// default (the photometric loss has little to hold on to in smooth blobs), and no stripes
// (their motion along themselves is ambiguous: with them the model ends at 61 % of zero
// flow instead of 47 %; docs/TRAINING.md, "The demo's recipe").
constexpr double kDemoDetail = 8, kDemoStripes = 0;

std::string g_out = "out/demo", g_device;
int g_train_pairs = 400, g_val_pairs = 24, g_panels = 4;
std::string g_steps = "";
bool g_quiet = false;

// Reuses a set an earlier demo wrote when it was made with the same count, size, detail,
// stripes and seed; otherwise (re)writes it.
void ensure_synth(const std::string& root, int count, const occ::data::synth::SynthConfig& sc,
                  uint64_t seed) {
  namespace fs = std::filesystem;
  const fs::path meta = fs::path(root) / "synth.json";
  if (fs::exists(meta)) {
    try {
      std::ifstream f(meta);
      const nlohmann::json j = nlohmann::json::parse(f);
      if (j.value("count", -1) == count && j.value("width", -1) == sc.w &&
          j.value("height", -1) == sc.h && j.value("detail", -1.0) == sc.detail &&
          j.value("stripes", -1.0) == sc.stripe_probability && j.value("seed", uint64_t(0)) == seed)
        return;
    } catch (const std::exception&) {
      // unreadable: written anew below
    }
    fs::remove_all(root);
  }
  occ::data::synth::write_synth_dataset(root, count, sc, seed);
}

int run_demo() {
  namespace fs = std::filesystem;
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  // Before the first Vulkan instance: the width README's figures were measured at.
  occ::prepare_lavapipe_width(occ::LavapipeWorkload::kReference);
  occ::train::TrainConfig cfg = occ::train::TrainConfig::demo(g_out);
  cfg.device = g_device;
  if (!g_steps.empty()) {
    // S1 alone: the demo's stage 1 with S1 steps; S1,S2,S3: the three stages of SPEC §6
    // after it (refinement in stage 3), each with its own cosine decay.
    int a = 0, b = 0, c = 0;
    char tail = 0;
    const int got = std::sscanf(g_steps.c_str(), "%d,%d,%d%c", &a, &b, &c, &tail);
    if (!(got == 1 || got == 3) || a < 0 || b < 0 || c < 0)
      throw std::runtime_error(
          fmt::format("--steps '{}' must be S1 or S1,S2,S3 (non-negative)", g_steps));
    occ::train::StageConfig s1 = cfg.stages[0];
    s1.steps = a;
    cfg.stages = {s1};
    if (got == 3) {
      auto more = occ::train::paper_stages(a, b, c);
      for (int i = 1; i < 3; ++i) {
        more[size_t(i)].lr = 1e-4f;
        more[size_t(i)].lr_schedule = "cosine";
        more[size_t(i)].lr_final = 0.05f;
        cfg.stages.push_back(more[size_t(i)]);
      }
    }
    cfg.val_interval = cfg.checkpoint_interval = std::max(1, cfg.total_steps() / 4);
  }
  fmt::print("occflow demo: output in {}\n", g_out);
  std::fflush(stdout);
  // Training frames a little larger than the crop so the raw windows have margins.
  occ::data::synth::SynthConfig train_synth;
  train_synth.w = train_synth.h = 144;
  train_synth.detail = kDemoDetail;
  train_synth.stripe_probability = kDemoStripes;
  train_synth.val_fraction = 0;
  occ::data::synth::SynthConfig val_synth;
  val_synth.w = val_synth.h = 128;
  val_synth.detail = kDemoDetail;
  val_synth.stripe_probability = kDemoStripes;
  val_synth.val_fraction = 0;
  ensure_synth(cfg.train[0].root, g_train_pairs, train_synth, 1);
  ensure_synth(cfg.val.root, g_val_pairs, val_synth, 1000003);
  fmt::print(
      "synthetic data: {} training pairs (144x144), {} held-out pairs (128x128, another seed)\n",
      g_train_pairs, g_val_pairs);
  fmt::print(
      "training a narrow model (lite's layout, widths 8 to 16) on {}x{} crops, batch {}: {} "
      "steps\n",
      cfg.crop_h, cfg.crop_w, cfg.batch, cfg.total_steps());
  std::fflush(stdout);
  occ::train::TrainOptions opt;
  opt.quiet = g_quiet;
  auto sum = occ::train::run_training(cfg, opt);
  if (sum.interrupted) return sum.signal ? 128 + sum.signal : 1;
  auto plots = occ::train::plot_log(sum.log, fs::path(g_out) / "plot");

  // Panels for a few held-out pairs with the final weights.
  occ::ContextOptions co;
  co.device = g_device;
  co.quiet = true;
  occ::Context ctx(co);
  std::shared_ptr<const occ::data::Dataset> val =
      occ::data::open_dataset("synth", cfg.val.root, "train");
  occ::Graph holder(ctx);
  occ::net::OccInpFlow model(cfg.model);
  model.declare(holder);
  holder.compile();
  occ::net::load_model_checkpoint(sum.last_checkpoint, holder, false);
  occ::train::Validator v(ctx, cfg.model, val, cfg.alpha1, cfg.alpha2);
  auto res = v.run(holder, cfg.stages.back().refine);
  fs::create_directories(fs::path(g_out) / "panels");
  for (int i = 0; i < g_panels && i < int(val->size()); ++i) {
    occ::data::Sample s = val->get(size_t(i));
    occ::data::FlowField est = v.predict(s.img1, s.img2);
    float mx = occ::viz::auto_max_flow(*s.flow);
    std::vector<std::pair<std::string, cv::Mat>> tiles = {
        {"frame 1", occ::viz::image_bgr(s.img1)},
        {"predicted flow", occ::viz::colorize(ctx, est, mx)},
        {"ground truth", occ::viz::colorize(ctx, *s.flow, mx)},
        {"end-point error", occ::viz::epe_map(est, *s.flow)}};
    if (s.occ) tiles.push_back({"occlusion (GT)", occ::viz::mask_bgr(*s.occ)});
    occ::viz::write_bgr(fs::path(g_out) / "panels" / fmt::format("{}.png", s.name),
                        occ::viz::panel(tiles));
  }
  // The classical baselines on the same held-out pairs, so the figure has a scale.
  std::vector<std::pair<std::string, double>> rows = {{"occflow (this model)", res.metrics.epe},
                                                      {"zero flow", res.zero.epe}};
  for (const char* m : {"farneback", "dis-medium"}) {
    occ::data::Evaluation e = occ::data::evaluate_dataset(
        *val, "synth", m,
        [m](const occ::data::Sample& s) { return occ::data::classical_flow(m, s.img1, s.img2); });
    rows.push_back({fmt::format("{} (OpenCV)", m), e.overall.epe});
  }
  double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  fmt::print("\nheld-out EPE on {} pairs ({:.0f}% of zero flow):\n", res.pairs,
             100.0 * res.metrics.epe / res.zero.epe);
  for (const auto& [name, epe] : rows) fmt::print("  {:<22} {:7.3f} px\n", name, epe);
  if (res.metrics.has_occ)
    fmt::print("  (the model: non-occluded {:.3f} px, occluded {:.3f} px)\n", res.metrics.epe_noc,
               res.metrics.epe_occ);
  fmt::print("checkpoint: {}\nlog: {}\n", sum.last_checkpoint.string(), sum.log.string());
  for (auto& p : plots) fmt::print("plot: {}\n", p.string());
  fmt::print("panels: {}\ntotal time {:.0f} s\n", (fs::path(g_out) / "panels").string(), secs);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "demo",
          "Synthesise data, train a narrow model for about 5 minutes, report beside the baselines");
      s->add_option("--out", g_out, "Output folder");
      s->add_option("--device", g_device, "Vulkan device index or name substring");
      s->add_option("--train-pairs", g_train_pairs, "Synthetic training pairs")
          ->check(CLI::Range(4, 99999));  // at least one batch of 4
      s->add_option("--val-pairs", g_val_pairs, "Held-out pairs")->check(CLI::Range(1, 99999));
      s->add_option("--steps", g_steps,
                    "S1: steps of the demo's stage 1; S1,S2,S3: also stages 2 and 3 of SPEC §6");
      s->add_flag("--quiet", g_quiet, "No progress line");
      return s;
    },
    run_demo);

}  // namespace

// occflow demo: the README's main job. On a fresh machine with no arguments it generates a
// synthetic training set and a held-out validation set, trains the `lite` preset at
// 128x128 through the three stages, prints the held-out EPE against zero-flow EPE, and
// writes the checkpoint, log, plots and colour-coded panels under the output folder.
#include <fmt/format.h>

#include <chrono>
#include <filesystem>

#include "data/dataset.h"
#include "data/metrics.h"
#include "data/synth/generator.h"
#include "engine/context.h"
#include "net/model_checkpoint.h"
#include "tools/commands.h"
#include "train/plot.h"
#include "train/trainer.h"
#include "train/validator.h"
#include "viz/render.h"

namespace {

std::string g_out = "out/demo", g_device;
int g_train_pairs = 400, g_val_pairs = 24, g_panels = 4;
std::string g_steps = "";
bool g_quiet = false;

int run_demo() {
  namespace fs = std::filesystem;
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  occ::train::TrainConfig cfg = occ::train::TrainConfig::demo(g_out);
  cfg.device = g_device;
  if (!g_steps.empty()) {
    int a = 0, b = 0, c = 0;
    if (std::sscanf(g_steps.c_str(), "%d,%d,%d", &a, &b, &c) != 3)
      throw std::runtime_error("--steps must be S1,S2,S3");
    cfg.stages = occ::train::paper_stages(a, b, c);
  }
  for (auto& s : cfg.stages) s.lr = s.name == "stage1" ? 4e-4f : 1e-4f;  // short schedule
  cfg.val_interval = cfg.total_steps();  // validate once at the end (and keep the best)
  fmt::print("occflow demo: output in {}\n", g_out);
  std::fflush(stdout);
  // Training frames a little larger than the crop so the raw windows have margins.
  occ::data::synth::SynthConfig train_synth;
  train_synth.w = train_synth.h = 144;
  train_synth.val_fraction = 0;
  occ::data::synth::SynthConfig val_synth;
  val_synth.w = val_synth.h = 128;
  val_synth.val_fraction = 0;
  if (!fs::exists(fs::path(cfg.train[0].root) / "synth.json"))
    occ::data::synth::write_synth_dataset(cfg.train[0].root, g_train_pairs, train_synth, 1);
  if (!fs::exists(fs::path(cfg.val.root) / "synth.json"))
    occ::data::synth::write_synth_dataset(cfg.val.root, g_val_pairs, val_synth, 1000003);
  fmt::print("synthetic data: {} training pairs (144x144), {} held-out pairs (128x128)\n",
             g_train_pairs, g_val_pairs);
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
  double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  fmt::print("\nheld-out EPE {:.3f} px vs zero-flow EPE {:.3f} px ({:.0f}% of it) on {} pairs\n",
             res.metrics.epe, res.zero.epe, 100.0 * res.metrics.epe / res.zero.epe, res.pairs);
  if (res.metrics.has_occ)
    fmt::print("  non-occluded {:.3f} px, occluded {:.3f} px\n", res.metrics.epe_noc,
               res.metrics.epe_occ);
  if (res.metrics.epe > 0.9 * res.zero.epe)
    fmt::print(
        "  (this network needs thousands of steps to beat zero flow, even trained on the ground\n"
        "   truth; see docs/TRAINING.md, \"Known behaviour in short runs\")\n");
  fmt::print("checkpoint: {}\nlog: {}\n", sum.last_checkpoint.string(), sum.log.string());
  for (auto& p : plots) fmt::print("plot: {}\n", p.string());
  fmt::print("panels: {}\ntotal time {:.0f} s\n", (fs::path(g_out) / "panels").string(), secs);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "demo", "Synthesise data, train `lite` at 128x128 through the three stages, report");
      s->add_option("--out", g_out, "Output folder");
      s->add_option("--device", g_device, "Vulkan device index or name substring");
      s->add_option("--train-pairs", g_train_pairs, "Synthetic training pairs");
      s->add_option("--val-pairs", g_val_pairs, "Held-out pairs");
      s->add_option("--steps", g_steps, "Steps per stage S1,S2,S3");
      s->add_flag("--quiet", g_quiet, "No progress line");
      return s;
    },
    run_demo);

}  // namespace

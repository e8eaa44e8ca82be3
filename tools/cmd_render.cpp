// occflow render: the offline flow renderer (docs/RENDER.md). FLOW (.flo or KITTI 16-bit
// PNG) -> the Middlebury colour coding (a compute shader on --device), optionally with a
// colour-wheel legend, sparse arrows, an end-point-error map against --gt and a panel.
// Given two frames instead of a flow file, it first predicts their flow with --model (by
// default the shipped model) and renders that.
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <optional>

#include "data/image_io.h"
#include "data/metrics.h"
#include "engine/runtime/context.h"
#include "engine/runtime/lavapipe_width.h"
#include "net/inference.h"
#include "tools/cli_checks.h"
#include "tools/commands.h"
#include "tools/conv_tuning_flag.h"
#include "tools/default_model.h"
#include "tools/flow_tools.h"
#include "viz/render.h"

namespace {

namespace fs = std::filesystem;

struct Opts {
  std::vector<std::string> inputs;  // FLOW, or IMG1 IMG2
  std::string out, device, gt, error_out, panel_img, panel_out, occ, model;
  float max_flow = 0;
  bool robust = false, legend = false;
  double percentile = 99.0;
  int arrows = 0;
} g;

fs::path with_suffix(const fs::path& out, const std::string& suffix) {
  return out.parent_path() / (out.stem().string() + suffix + out.extension().string());
}

int run_render() {
  using namespace occ;
  const bool predict = g.inputs.size() == 2;
  const std::string& flow_name = g.inputs[0];
  std::optional<data::Image> img1, img2;
  data::FlowField flow;
  if (predict) {
    if (!g.model.empty() && !fs::exists(g.model))
      throw std::invalid_argument(fmt::format("{}: model checkpoint not found", g.model));
    img1 = data::read_image(g.inputs[0]);
    img2 = data::read_image(g.inputs[1]);
    if (img1->w != img2->w || img1->h != img2->h)
      throw std::invalid_argument(fmt::format("{} is {}x{} but {} is {}x{}: frames must match",
                                              g.inputs[0], img1->w, img1->h, g.inputs[1], img2->w,
                                              img2->h));
    flow = data::FlowField(img1->w, img1->h);  // its size, for the checks below
  } else {
    if (!g.model.empty())
      throw std::invalid_argument("render: --model is for two frames (IMG1 IMG2), not a flow file");
    flow = viz::read_flow_file(flow_name);
  }
  std::optional<data::FlowField> gt;
  if (!g.gt.empty()) {
    gt = viz::read_flow_file(g.gt);
    if (gt->w != flow.w || gt->h != flow.h)
      throw std::invalid_argument(fmt::format("{} is {}x{} but the ground truth {} is {}x{}",
                                              flow_name, flow.w, flow.h, g.gt, gt->w, gt->h));
  }
  // Every input read and every output checked before any work, so a bad path costs nothing
  // and leaves nothing behind.
  std::optional<data::Image> frame;
  std::optional<data::Mask> occ_mask;
  if (!g.panel_img.empty() || predict) {
    frame = g.panel_img.empty() ? *img1 : data::read_image(g.panel_img);
    if (frame->w != flow.w || frame->h != flow.h)
      throw std::invalid_argument(fmt::format("{} is {}x{} but the flow is {}x{}", g.panel_img,
                                              frame->w, frame->h, flow.w, flow.h));
    if (!g.occ.empty()) {
      occ_mask = data::read_mask(g.occ);
      if (occ_mask->w != flow.w || occ_mask->h != flow.h)
        throw std::invalid_argument(fmt::format("{} is {}x{} but the flow is {}x{}", g.occ,
                                                occ_mask->w, occ_mask->h, flow.w, flow.h));
    }
  }
  const fs::path err_out = g.error_out.empty() ? with_suffix(g.out, "_epe") : fs::path(g.error_out);
  const fs::path panel_out =
      g.panel_out.empty() ? with_suffix(g.out, "_panel") : fs::path(g.panel_out);
  data::check_writable(g.out, "colour-coded flow");
  if (gt) data::check_writable(err_out, "error map");
  if (frame) data::check_writable(panel_out, "panel");

  ContextOptions co;
  co.device = g.device;
  co.quiet = true;
  // Before the context: lavapipe at its default width, whose pipelines build faster.
  if (predict) occ::prepare_lavapipe_width(occ::LavapipeWorkload::kOnePair);
  Context ctx(co);
  if (predict) {
    tools::use_one_pair_tuning(ctx);
    const std::string model = tools::resolve_model(g.model);
    net::FlowPredictor pred(ctx, model);
    const net::FlowPrediction p = pred.predict(tools::view(*img1), tools::view(*img2));
    for (float v : p.flow)
      if (!std::isfinite(v))
        throw std::runtime_error(fmt::format("{}: the predicted flow is not finite", model));
    flow = tools::to_flow(p.w, p.h, p.flow);
    fmt::print("predicted the flow of {} -> {} ({}x{}) with {}\n", g.inputs[0], g.inputs[1], p.w,
               p.h, model);
  }
  // One normalisation for flow and ground truth, so their colours compare; taken from the
  // ground truth when there is one.
  float max_flow =
      g.max_flow > 0 ? g.max_flow : viz::auto_max_flow(gt ? *gt : flow, g.robust, g.percentile);

  auto decorate = [&](cv::Mat img, const data::FlowField& f) {
    if (g.arrows > 0) viz::draw_arrows(img, f, g.arrows);
    if (g.legend) viz::add_legend(ctx, img, max_flow);
    return img;
  };
  cv::Mat flow_img = decorate(viz::colorize(ctx, flow, max_flow), flow);
  viz::write_bgr(g.out, flow_img);
  fmt::print("wrote {} ({}x{}, max_flow {:.4g} px{}, {} of {} pixels valid, device {})\n", g.out,
             flow.w, flow.h, max_flow,
             g.max_flow > 0 ? ""
             : g.robust     ? fmt::format(", {:g}th percentile", g.percentile)
                            : ", largest magnitude",
             flow.count_valid(), size_t(flow.w) * flow.h, ctx.info().name);

  cv::Mat gt_img, err_img;
  if (gt) {
    data::FlowMetrics m = data::evaluate_flow(flow, *gt);
    err_img = viz::epe_map(flow, *gt);
    viz::write_bgr(err_out, err_img);
    fmt::print("EPE {:.4f} px over {} valid ground-truth pixels (Fl-all {:.2f} %)\n", m.epe,
               m.n_valid, m.fl_all);
    fmt::print("wrote {} (end-point error, log2 bins 0.1875 .. 48 px)\n", err_out.string());
    gt_img = decorate(viz::colorize(ctx, *gt, max_flow), *gt);
  }
  if (frame) {
    std::vector<std::pair<std::string, cv::Mat>> tiles = {{"frame", viz::image_bgr(*frame)},
                                                          {"flow", flow_img}};
    if (gt) {
      tiles.push_back({"ground truth", gt_img});
      tiles.push_back({"end-point error", err_img});
    }
    if (occ_mask) tiles.push_back({"occlusion", viz::mask_bgr(*occ_mask)});
    cv::Mat p = viz::panel(tiles);
    viz::write_bgr(panel_out, p);
    fmt::print("wrote {} ({}x{}, {} tiles)\n", panel_out.string(), p.cols, p.rows, tiles.size());
  }
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "render", "Colour-code a flow field (.flo or KITTI PNG) with the Middlebury wheel");
      s->add_option("input", g.inputs,
                    "Flow file (.flo or KITTI 16-bit .png), or two frames IMG1 IMG2 whose flow "
                    "is predicted first (a panel is written too)")
          ->required()
          ->expected(1, 2);
      s->add_option("-o,--out", g.out, "Output image (.png)")->required();
      auto* mf = s->add_option("--max-flow", g.max_flow,
                               "Normalise by this magnitude in px (default: automatic)")
                     ->check(occ::tools::FiniteRange(1e-6, 1e30));
      auto* rb = s->add_flag(
          "--robust", g.robust,
          "Automatic normalisation by a percentile of the valid magnitudes, not the max");
      rb->excludes(mf);
      s->add_option("--percentile", g.percentile, "Percentile for --robust (default 99)")
          ->check(CLI::Range(0.0, 100.0))
          ->needs(rb);
      s->add_flag("--legend", g.legend, "Add a colour-wheel inset (bottom right)");
      s->add_option("--arrows", g.arrows, "Overlay an arrow every N pixels")
          ->check(CLI::Range(1, 4096));
      s->add_option("--gt", g.gt, "Ground truth (.flo or KITTI .png): error map and EPE");
      s->add_option("--error-out", g.error_out, "Error map output (default OUT_epe.png)")
          ->needs("--gt");
      s->add_option("--panel", g.panel_img,
                    "Frame 1: write a panel frame | flow | gt | error | occlusion");
      s->add_option("--panel-out", g.panel_out, "Panel output (default OUT_panel.png)")
          ->needs("--panel");
      s->add_option("--occ", g.occ, "Occlusion mask (1 / 255 = occluded) for the panel")
          ->needs("--panel");
      s->add_option(
          "--model", g.model,
          "With IMG1 IMG2: checkpoint or model file (default: models/default.safetensors)");
      s->add_option("--device", g.device, "Device index or name substring");
      return s;
    },
    run_render);

}  // namespace

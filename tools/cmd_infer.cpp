// occflow infer: optical flow with a trained checkpoint (docs/INFERENCE.md). One pair
// IMG1 IMG2 -> .flo / colour PNG / KITTI PNG / occlusion mask / backward flow, or every
// consecutive pair of a frame folder or a video -> per-pair .flo and PNG (and optionally a
// colour-coded video), with a progress bar on stderr. With --adapt N, the model first
// adapts to the input's own pairs (tools/infer_adapt.h).
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <opencv2/videoio.hpp>
#include <optional>

#include "data/dataset.h"
#include "data/datasets/pair_dataset.h"
#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "engine/runtime/lavapipe_width.h"
#include "net/inference.h"
#include "tools/arg_parse.h"
#include "tools/cli_checks.h"
#include "tools/commands.h"
#include "tools/conv_tuning_flag.h"
#include "tools/default_model.h"
#include "tools/flow_tools.h"
#include "tools/infer_adapt.h"
#include "train/signals.h"
#include "viz/render.h"

namespace {

namespace fs = std::filesystem;
using namespace occ;

struct Opts {
  std::string model, img1, img2, flo, png, kitti, occ, backward, device;
  std::string frames, video, out_dir, out_video, pairs;
  int stride = 1;
  float max_flow = 0, fps = 0;
  bool no_refine = false;
  int max_tile_pixels = 0, tile_overlap = -1;
  tools::AdaptFlags adapt;
} o;

// The predictor, and the adapted step graph whose weights it reads (when --adapt).
struct Model {
  std::unique_ptr<Context> ctx;
  std::unique_ptr<train::Adapter> adapter;
  std::unique_ptr<net::FlowPredictor> pred;
  train::AdaptResult adapted;
};

net::PredictorOptions predictor_options() {
  net::PredictorOptions po;
  po.context.device = o.device;
  po.context.quiet = true;
  if (o.no_refine) po.refine = false;
  if (o.max_tile_pixels > 0) po.tiles.max_pixels = o.max_tile_pixels;
  if (o.tile_overlap >= 0) po.tiles.overlap = o.tile_overlap;
  return po;
}

// NaN or Inf in a prediction is an error, not an output: it would read as a flow.
void require_finite_flow(const std::vector<float>& v, const std::string& what) {
  size_t bad = 0;
  for (float x : v) bad += std::isfinite(x) ? 0 : 1;
  if (bad)
    throw std::runtime_error(fmt::format(
        "the network gave {} non-finite values (NaN or Inf) of {} in the {}; nothing written for "
        "it",
        bad, v.size(), what));
}

void write_colour(Context& ctx, const fs::path& path, const data::FlowField& f) {
  float m = o.max_flow > 0 ? o.max_flow : viz::auto_max_flow(f);
  viz::write_bgr(path, viz::colorize(ctx, f, m));
}

// Adapts (when asked) on `pairs`, then makes the predictor. Empty pred: stopped by a signal.
// one_pair: the graph runs once (a single pair), so its pipelines' build is most of the wait.
Model load_model(std::shared_ptr<const data::Dataset> pairs, bool one_pair) {
  Model m;
  net::PredictorOptions po = predictor_options();
  // Before the context: lavapipe at its default width, whose pipelines build faster.
  if (one_pair && o.adapt.steps == 0) prepare_lavapipe_width(LavapipeWorkload::kOnePair);
  m.ctx = std::make_unique<Context>(po.context);
  if (o.adapt.steps == 0) {  // else the training step's tiles
    if (one_pair)
      tools::use_one_pair_tuning(*m.ctx);
    else
      tools::use_inference_tuning(*m.ctx);
  }
  m.adapter = tools::run_adaptation(*m.ctx, o.model, std::move(pairs), o.adapt, &m.adapted);
  if (m.adapted.interrupted) return m;
  if (m.adapter && !o.no_refine) po.refine = m.adapter->refine();
  m.pred = std::make_unique<net::FlowPredictor>(*m.ctx, o.model, po);
  if (m.adapter) m.pred->use_weights_of(m.adapter->graph());
  return m;
}

int stopped(const char* when) {
  fmt::print(stderr, "occflow: stopped by signal {} {}\n", train::stop_signal(), when);
  return 128 + (train::stop_signal() ? train::stop_signal() : SIGTERM);
}

int run_pair() {
  if (o.img1.empty() || o.img2.empty())
    throw std::invalid_argument("infer: give IMG1 IMG2, or --frames DIR / --video FILE");
  for (const auto& [opt, val] : {std::pair<const char*, const std::string&>{"--out", o.out_dir},
                                 {"--out-video", o.out_video},
                                 {"--pairs", o.pairs}})
    if (!val.empty())
      throw std::invalid_argument(fmt::format("infer: {} is for --frames / --video", opt));
  // Inputs and outputs first (cheap, clear errors), then the model and the device.
  o.model = tools::resolve_model(o.model);
  if (!fs::exists(o.model))
    throw std::invalid_argument(fmt::format("{}: model checkpoint not found", o.model));
  std::string flo = o.flo;
  if (flo.empty() && o.png.empty() && o.kitti.empty() && o.occ.empty() && o.backward.empty())
    flo = "flow.flo";
  const std::vector<std::pair<std::string, const char*>> outputs = {{flo, "forward flow"},
                                                                    {o.png, "colour-coded flow"},
                                                                    {o.kitti, "KITTI flow PNG"},
                                                                    {o.occ, "occlusion mask"},
                                                                    {o.backward, "backward flow"}};
  for (const auto& [path, what] : outputs)
    if (!path.empty()) data::check_writable(path, what);
  tools::check_adapt_flags(o.adapt);
  data::Image a = data::read_image(o.img1), b = data::read_image(o.img2);
  if (a.w != b.w || a.h != b.h)
    throw std::invalid_argument(fmt::format("{} is {}x{} but {} is {}x{}: frames must match",
                                            o.img1, a.w, a.h, o.img2, b.w, b.h));
  std::shared_ptr<const data::Dataset> pair;
  if (o.adapt.steps > 0)
    pair = std::make_shared<data::PairDataset>(
        "pair",
        std::vector<data::PairFiles>{
            {fs::path(o.img1).stem().string(), o.img1, o.img2, {}, {}, {}, {}, {}, {}, {}}});
  Model model = load_model(pair, true);
  if (!model.pred) return stopped("during adaptation; nothing written");
  net::FlowPredictor& pred = *model.pred;
  const bool want_b = !o.backward.empty();
  auto t0 = std::chrono::steady_clock::now();
  const net::Outputs wanted = want_b           ? net::Outputs::kBothDirections
                              : !o.occ.empty() ? net::Outputs::kFlowAndMask
                                               : net::Outputs::kFlow;
  net::FlowPrediction p = pred.predict(tools::view(a), tools::view(b), wanted);
  double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print(
      "flow {}x{} (network input {}x{}{}, refine {}, device {}) in {:.3f} s (graph build {:.3f} s, "
      "run {:.3f} s)\n",
      p.w, p.h, pred.padded_w(), pred.padded_h(),
      pred.last_tiles() > 1 ? fmt::format(" x {} tiles", pred.last_tiles()) : "",
      pred.refine() ? "on" : "off", pred.context().info().name, sec, pred.build_seconds(),
      pred.run_seconds());

  if (train::stop_requested()) return stopped("before the outputs were written; nothing written");
  require_finite_flow(p.flow, "forward flow");
  if (want_b) require_finite_flow(p.flow_b, "backward flow");
  data::FlowField f = tools::to_flow(p.w, p.h, p.flow);
  auto wrote = [](const std::string& path, const char* what) {
    fmt::print("wrote {} ({})\n", path, what);
  };
  if (!flo.empty()) {
    data::write_flo(flo, f);
    wrote(flo, "forward flow, .flo");
  }
  if (!o.png.empty()) {
    write_colour(pred.context(), o.png, f);
    wrote(o.png, "colour-coded forward flow");
  }
  if (!o.kitti.empty()) {
    data::write_kitti_flow(o.kitti, f);
    wrote(o.kitti, "forward flow, KITTI 16-bit PNG");
  }
  if (!o.occ.empty()) {
    data::Mask m = tools::to_mask(p.w, p.h, p.occ);
    data::write_mask(o.occ, m);
    fmt::print("wrote {} (occlusion mask M_f, {} of {} pixels occluded)\n", o.occ, m.count(),
               m.data.size());
  }
  if (want_b) {
    data::write_flo(o.backward, tools::to_flow(p.w, p.h, p.flow_b));
    wrote(o.backward, "backward flow, .flo");
  }
  return 0;
}

// --pairs A:B (A: to the end, :B from the start), 0-based, B exclusive.
void parse_pairs(const std::string& s, size_t& first, size_t& end) {
  const size_t colon = s.find(':');
  int64_t a = 0, b = INT64_MAX;
  const std::string sa = s.substr(0, colon),
                    sb = colon == std::string::npos ? "" : s.substr(colon + 1);
  if (colon == std::string::npos || (!sa.empty() && !tools::parse_int(sa, a)) ||
      (!sb.empty() && !tools::parse_int(sb, b)) || a < 0 || b <= a)
    throw std::invalid_argument(fmt::format(
        "--pairs '{}': expected A:B with 0 <= A < B (A: to the end, :B from the start)", s));
  first = size_t(a);
  end = size_t(b);
}

int run_sequence() {
  if (o.out_dir.empty()) throw std::invalid_argument("infer: --frames / --video need --out DIR");
  for (const auto& [opt, val] : {std::pair<const char*, const std::string&>{"-o", o.flo},
                                 {"--png", o.png},
                                 {"--kitti", o.kitti},
                                 {"--occ", o.occ},
                                 {"--backward", o.backward},
                                 {"IMG1", o.img1}})
    if (!val.empty())
      throw std::invalid_argument(
          fmt::format("infer: {} is for a single pair, not --frames / --video", opt));
  o.model = tools::resolve_model(o.model);
  if (!fs::exists(o.model))
    throw std::invalid_argument(fmt::format("{}: model checkpoint not found", o.model));
  const bool video = !o.video.empty();
  if (video && !fs::exists(o.video))
    throw std::invalid_argument(fmt::format("{}: video file not found", o.video));
  if (video && fs::is_directory(o.video))
    throw std::invalid_argument(
        fmt::format("{}: is a folder; --video takes a file (--frames takes a folder)", o.video));
  if (!video && !fs::is_directory(o.frames))
    throw std::invalid_argument(fmt::format("{}: {}", o.frames,
                                            fs::exists(o.frames)
                                                ? "not a folder (--frames takes a folder)"
                                                : "frame folder not found"));
  {
    std::error_code ec;
    fs::create_directories(o.out_dir, ec);
    if (ec)
      throw std::invalid_argument(
          fmt::format("{}: cannot create the output folder: {}", o.out_dir, ec.message()));
    data::check_writable_folder(o.out_dir, "flows");
    if (!o.out_video.empty()) data::check_writable(o.out_video, "video");
  }
  tools::check_adapt_flags(o.adapt);
  std::shared_ptr<const data::Dataset> ds =
      video ? data::open_dataset("video", o.video, fmt::format("stride={}", o.stride))
            : data::open_dataset("frames", o.frames, fmt::format("stride={}", o.stride));
  size_t first = 0;
  const size_t all_pairs = ds->size();
  if (!o.pairs.empty()) {
    size_t end = 0;
    parse_pairs(o.pairs, first, end);
    ds = data::pair_range(ds, first, end, video ? o.video : o.frames);
  }
  Model model = load_model(ds, false);
  if (!model.pred) return stopped("during adaptation; nothing written");
  net::FlowPredictor& pred = *model.pred;

  cv::VideoWriter writer;
  double fps = o.fps;
  if (!o.out_video.empty() && fps <= 0) {
    if (video) {
      cv::VideoCapture cap(o.video);
      fps = cap.isOpened() ? cap.get(cv::CAP_PROP_FPS) : 0.0;
    }
    if (!(fps > 0 && fps < 1000)) fps = 25.0;
  }
  const size_t n = ds->size();
  fmt::print(stderr, "{} pairs from {} (stride {}{}), device {}\n", n, video ? o.video : o.frames,
             o.stride,
             n == all_pairs
                 ? std::string()
                 : fmt::format("; pairs {} to {} of {}", first, first + n - 1, all_pairs),
             pred.context().info().name);
  tools::Progress bar(n, "pairs");
  int vw = 0, vh = 0;
  for (size_t i = 0; i < n; ++i) {
    if (train::stop_requested())
      return stopped(
          fmt::format("after {} of {} pairs (each flow written is whole)", i, n).c_str());
    data::Sample s = ds->get(i);  // throws, naming both files, when the frames differ in size
    net::FlowPrediction p = pred.predict(tools::view(s.img1), tools::view(s.img2));
    require_finite_flow(p.flow, fmt::format("flow of pair {} ({})", i, s.name));
    data::FlowField f = tools::to_flow(p.w, p.h, p.flow);
    std::string stem = video ? fmt::format("{:06d}", first + i) : s.name;
    data::write_flo(fs::path(o.out_dir) / (stem + ".flo"), f);
    float m = o.max_flow > 0 ? o.max_flow : viz::auto_max_flow(f);
    cv::Mat colour = viz::colorize(pred.context(), f, m);
    viz::write_bgr(fs::path(o.out_dir) / (stem + ".png"), colour);
    if (!o.out_video.empty()) {
      if (!writer.isOpened()) {
        vw = p.w;
        vh = p.h;
        if (!writer.open(o.out_video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                         cv::Size(vw, vh)))
          throw std::runtime_error(
              fmt::format("{}: cannot open for writing (MJPG video, e.g. .avi)", o.out_video));
      }
      if (p.w != vw || p.h != vh)
        throw std::invalid_argument(
            fmt::format("pair {} ({}) is {}x{} but the video {} is {}x{}: frame sizes differ", i,
                        s.name, p.w, p.h, o.out_video, vw, vh));
      writer.write(colour);
    }
    bar.update(i + 1);
  }
  fmt::print("wrote {} flows (.flo + .png) to {}\n", n, o.out_dir);
  if (writer.isOpened()) {
    writer.release();
    fmt::print("wrote {} ({} frames, {}x{}, {:g} fps, MJPG)\n", o.out_video, n, vw, vh, fps);
  }
  return 0;
}

int run_infer() {
  // SIGINT / SIGTERM end the run between pairs (or adaptation steps) with what is whole.
  train::install_stop_handlers();
  if (!o.frames.empty() || !o.video.empty()) return run_sequence();
  return run_pair();
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand(
          "infer", "Optical flow of an image pair (or every pair of a frame folder / video)");
      s->add_option("--model", o.model,
                    "Checkpoint or model file (.safetensors; default: models/default.safetensors)");
      s->add_option("img1", o.img1, "First frame");
      s->add_option("img2", o.img2, "Second frame");
      s->add_option("-o,--output", o.flo, "Forward flow .flo (default flow.flo if nothing else)");
      s->add_option("--png", o.png, "Colour-coded forward flow (.png)");
      s->add_option("--kitti", o.kitti, "Forward flow as a KITTI 16-bit PNG");
      s->add_option("--occ", o.occ, "Occlusion mask M_f (0 / 255 PNG, white = occluded)");
      s->add_option("--backward", o.backward, "Backward flow (frame 2 -> 1) .flo");
      s->add_option("--max-flow", o.max_flow,
                    "Colour normalisation in px (default: each flow's largest magnitude)")
          ->check(occ::tools::FiniteRange(1e-6, 1e30));
      auto* fr = s->add_option("--frames", o.frames, "Folder of frames (sorted by name)");
      auto* vi = s->add_option("--video", o.video, "Video file (read with OpenCV)");
      fr->excludes(vi);
      s->add_option("--stride", o.stride, "Pairs (i, i + S) (default 1)")
          ->check(CLI::Range(1, 100000));
      s->add_option("--out", o.out_dir, "Output folder for --frames / --video");
      s->add_option("--pairs", o.pairs,
                    "Only pairs A to B - 1 of --frames / --video (A:B, 0-based; A: or :B)");
      s->add_option("--out-video", o.out_video, "Colour-coded video of the flows (MJPG, .avi)");
      s->add_option("--fps", o.fps, "Frame rate of --out-video (default: the source's, else 25)")
          ->check(CLI::Range(0.01, 1000.0));
      s->add_flag("--no-refine", o.no_refine, "Run without the refinement blocks");
      s->add_option("--device", o.device, "Device index or name substring");
      s->add_option("--max-tile-pixels", o.max_tile_pixels,
                    "Predict frames past this many (padded) pixels in overlapping tiles "
                    "(default 2088960 = 1920x1088)")
          ->check(CLI::Range(4096, 1 << 26));
      s->add_option("--tile-overlap", o.tile_overlap,
                    "Pixels shared by neighbouring tiles, blended (default 128)")
          ->check(CLI::Range(0, 1024));
      tools::add_adapt_flags(s, o.adapt);
      return s;
    },
    run_infer);

}  // namespace

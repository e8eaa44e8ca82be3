#include "net/inference.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "engine/graph/graph.h"
#include "engine/io/checkpoint.h"
#include "engine/ops/copy.h"
#include "engine/runtime/transfer.h"
#include "net/model.h"
#include "net/occlusion.h"

namespace occ::net {
namespace {

// Forward-only graph ops around the network: replicate padding and the crop back.
Value pad_op(Graph& g, Value x, int H, int W) {
  Shape s = g.shape(x);
  Value y = g.tensor({s.n, s.c, H, W}, "images.padded");
  OpDef op;
  op.name = "pad_replicate";
  op.inputs = {x};
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) {
    ops::pad_replicate(rec, io.in(0), io.out(0));
  };
  g.add(std::move(op));
  return y;
}

Value crop_op(Graph& g, Value x, int h, int w) {
  Shape s = g.shape(x);
  Value y = g.tensor({s.n, s.c, h, w}, "flow.cropped");
  OpDef op;
  op.name = "crop";
  op.inputs = {x};
  op.outputs = {y};
  op.forward = [](Recorder& rec, const NodeIO& io) { ops::crop(rec, io.in(0), io.out(0)); };
  g.add(std::move(op));
  return y;
}

bool parse_bool(const std::string& key, const std::string& s, const std::filesystem::path& path) {
  std::string v = s;
  std::transform(v.begin(), v.end(), v.begin(), [](unsigned char c) { return std::tolower(c); });
  if (v == "1" || v == "true" || v == "on" || v == "yes") return true;
  if (v == "0" || v == "false" || v == "off" || v == "no") return false;
  throw FileError(fmt::format("{}: metadata '{}' = '{}' is not a boolean", path.string(), key, s));
}

float parse_float(const std::string& key, const std::string& s, const std::filesystem::path& path) {
  try {
    size_t used = 0;
    float f = std::stof(s, &used);
    if (used == s.size() && std::isfinite(f) && f >= 0) return f;
  } catch (...) {
  }
  throw FileError(
      fmt::format("{}: metadata '{}' = '{}' is not a finite number >= 0", path.string(), key, s));
}

}  // namespace

FlowPredictor::FlowPredictor(const std::filesystem::path& checkpoint,
                             const PredictorOptions& opts) {
  init(checkpoint, opts);  // the file first: a bad path fails before any device work
  ContextOptions co = opts.context;
  owned_ctx_ = std::make_unique<Context>(co);
  ctx_ = owned_ctx_.get();
}

FlowPredictor::FlowPredictor(Context& ctx, const std::filesystem::path& checkpoint,
                             const PredictorOptions& opts)
    : ctx_(&ctx) {
  init(checkpoint, opts);
}

FlowPredictor::FlowPredictor(Context& ctx, const ModelConfig& cfg, const PredictorOptions& opts)
    : ctx_(&ctx) {
  cfg.validate();
  info_.config = cfg;
  if (opts.refine) refine_ = *opts.refine;
  if (opts.alpha1) alpha1_ = *opts.alpha1;
  if (opts.alpha2) alpha2_ = *opts.alpha2;
  tiles_ = opts.tiles;
}

FlowPredictor::~FlowPredictor() = default;

void FlowPredictor::use_weights_of(const Graph& source) {
  source_ = &source;
  if (graph_) copy_weights_from_source();
}

void FlowPredictor::set_refine(bool refine) {
  if (refine != refine_) graph_.reset();
  refine_ = refine;
}

void FlowPredictor::copy_weights_from_source() {
  for (const auto& p : source_->parameters())
    upload(*ctx_, graph_->parameter_named(p.name).data, download(*ctx_, p.data));
}

void FlowPredictor::init(const std::filesystem::path& checkpoint, const PredictorOptions& opts) {
  path_ = checkpoint;
  if (!std::filesystem::exists(checkpoint))
    throw FileError(fmt::format("{}: model checkpoint not found", checkpoint.string()));
  try {
    weights_ = read_safetensors(checkpoint);
    info_ = read_checkpoint_info(checkpoint);  // validates the config
  } catch (const FileError& e) {
    throw FileError(fmt::format("{} (not a readable occflow model checkpoint)", e.what()));
  }
  // Inference needs no optimizer state: drop the moments to halve the host copy.
  std::erase_if(weights_.tensors, [](const StTensor& t) {
    return t.name.rfind("adam.m.", 0) == 0 || t.name.rfind("adam.v.", 0) == 0;
  });
  require_finite(weights_, checkpoint);  // before any work, not at the first frame
  const auto& meta = info_.metadata;
  refine_ = true;
  if (auto it = meta.find("refine"); it != meta.end())
    refine_ = parse_bool("refine", it->second, checkpoint);
  if (opts.refine) refine_ = *opts.refine;
  if (auto it = meta.find("alpha1"); it != meta.end())
    alpha1_ = parse_float("alpha1", it->second, checkpoint);
  if (auto it = meta.find("alpha2"); it != meta.end())
    alpha2_ = parse_float("alpha2", it->second, checkpoint);
  if (opts.alpha1) alpha1_ = *opts.alpha1;
  if (opts.alpha2) alpha2_ = *opts.alpha2;
  tiles_ = opts.tiles;
}

void FlowPredictor::build(int w, int h, int n, bool both) {
  auto t0 = std::chrono::steady_clock::now();
  graph_.reset();  // free the old graph's memory before allocating the new one
  const int H = padded_size(h), W = padded_size(w);
  auto g = std::make_unique<Graph>(*ctx_);
  OccInpFlow model(info_.config);
  g->segment("input");
  Value images = g->input("images", {2 * n, 3, h, w});
  Value x = (H == h && W == w) ? images : pad_op(*g, images, H, W);
  ModelOutputs out = model.forward(*g, x, ModelOptions{refine_, alpha1_, alpha2_, !both});
  g->segment("output");
  Value flow = (H == h && W == w) ? out.flow : crop_op(*g, out.flow, h, w);
  g->keep(flow, "flow");
  if (both) g->keep(occlusion_masks(*g, flow, alpha1_, alpha2_).occ, "occ");
  g->compile();
  graph_ = std::move(g);
  if (source_)
    copy_weights_from_source();
  else if (path_.empty())
    throw std::logic_error("FlowPredictor: no weights (call use_weights_of first)");
  else
    load_into(weights_, path_, *graph_, /*with_optimizer=*/false);
  w_ = w;
  h_ = h;
  n_ = n;
  both_ = both;
  pad_w_ = W;
  pad_h_ = H;
  ++builds_;
  build_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

FlowPrediction FlowPredictor::predict(const ImageView& img1, const ImageView& img2,
                                      Outputs outputs) {
  return std::move(predict_batch({img1}, {img2}, outputs).front());
}

FlowPrediction FlowPredictor::predict_tiled(const ImageView& img1, const ImageView& img2,
                                            Outputs outputs, const TilePlan& plan) {
  const bool backward = outputs == Outputs::kBothDirections, mask = outputs != Outputs::kFlow;
  const int W = img1.w, H = img1.h, tw = plan.tile_w, th = plan.tile_h, ov = tiles_.overlap;
  const size_t plane = size_t(W) * H, tplane = size_t(tw) * th;
  FlowPrediction out;
  out.w = W;
  out.h = H;
  std::vector<float> acc_f(2 * plane, 0.f), acc_b(backward ? 2 * plane : 0, 0.f);
  std::vector<float> acc_o(mask ? plane : 0, 0.f), acc_ob(backward ? plane : 0, 0.f),
      wsum(plane, 0.f);
  std::vector<float> t1(3 * tplane), t2(3 * tplane);
  double run_s = 0;
  for (int y0 : plan.y0)
    for (int x0 : plan.x0) {
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < th; ++y) {
          const size_t src = size_t(c) * plane + size_t(y0 + y) * W + x0;
          std::memcpy(&t1[size_t(c) * tplane + size_t(y) * tw], img1.data + src,
                      tw * sizeof(float));
          std::memcpy(&t2[size_t(c) * tplane + size_t(y) * tw], img2.data + src,
                      tw * sizeof(float));
        }
      const FlowPrediction p =
          std::move(run_batch({{tw, th, t1.data()}}, {{tw, th, t2.data()}}, outputs).front());
      run_s += run_s_;
      for (int y = 0; y < th; ++y) {
        const float wy = tile_weight(y, th, y0, H, ov);
        for (int x = 0; x < tw; ++x) {
          const float wgt = wy * tile_weight(x, tw, x0, W, ov);
          const size_t d = size_t(y0 + y) * W + x0 + x, s = size_t(y) * tw + x;
          wsum[d] += wgt;
          acc_f[d] += wgt * p.flow[s];
          acc_f[plane + d] += wgt * p.flow[tplane + s];
          if (mask) acc_o[d] += wgt * p.occ[s];
          if (backward) {
            acc_b[d] += wgt * p.flow_b[s];
            acc_b[plane + d] += wgt * p.flow_b[tplane + s];
            acc_ob[d] += wgt * p.occ_b[s];
          }
        }
      }
    }
  run_s_ = run_s;
  last_tiles_ = int(plan.x0.size() * plan.y0.size());
  auto finish = [&](std::vector<float>& f, std::vector<float>& o, std::vector<float>& fo,
                    std::vector<uint8_t>& mo) {
    fo.resize(2 * plane);
    mo.resize(o.empty() ? 0 : plane);
    for (size_t i = 0; i < plane; ++i) {
      fo[i] = f[i] / wsum[i];
      fo[plane + i] = f[plane + i] / wsum[i];
      if (!o.empty()) mo[i] = o[i] / wsum[i] > 0.5f ? 1 : 0;
    }
  };
  finish(acc_f, acc_o, out.flow, out.occ);
  if (backward) finish(acc_b, acc_ob, out.flow_b, out.occ_b);
  return out;
}

std::vector<FlowPrediction> FlowPredictor::predict_batch(const std::vector<ImageView>& img1,
                                                         const std::vector<ImageView>& img2,
                                                         Outputs outputs) {
  if (!img1.empty() && img1.size() == img2.size()) {
    const TilePlan plan = plan_tiles(std::max(1, img1[0].w), std::max(1, img1[0].h), tiles_);
    if (plan.tiled()) {
      std::vector<FlowPrediction> res;
      for (size_t i = 0; i < img1.size(); ++i) {
        if (img2[i].w != img1[0].w || img2[i].h != img1[0].h || img1[i].w != img1[0].w ||
            img1[i].h != img1[0].h || !img1[i].data || !img2[i].data)
          break;  // run_batch names the mismatch
        res.push_back(predict_tiled(img1[i], img2[i], outputs, plan));
      }
      if (res.size() == img1.size()) return res;
    }
  }
  last_tiles_ = 1;
  return run_batch(img1, img2, outputs);
}

std::vector<FlowPrediction> FlowPredictor::run_batch(const std::vector<ImageView>& img1,
                                                     const std::vector<ImageView>& img2,
                                                     Outputs outputs) {
  const bool backward = outputs == Outputs::kBothDirections;
  // The forward direction alone where nothing needs V_b (the refinement's masks need it).
  const bool both = outputs != Outputs::kFlow || refine_;
  if (img1.empty() || img1.size() != img2.size())
    throw std::invalid_argument(fmt::format(
        "FlowPredictor: need as many first as second frames (got {} and {}), at least one",
        img1.size(), img2.size()));
  const int w = img1[0].w, h = img1[0].h, n = int(img1.size());
  if (w < 1 || h < 1) throw std::invalid_argument("FlowPredictor: empty image");
  for (size_t i = 0; i < img1.size(); ++i)
    for (const ImageView* v : {&img1[i], &img2[i]})
      if (v->w != w || v->h != h || !v->data)
        throw std::invalid_argument(
            fmt::format("FlowPredictor: pair {} is {}x{} / {}x{}, the batch is {}x{}", i, img1[i].w,
                        img1[i].h, img2[i].w, img2[i].h, w, h));
  if (!graph_ || w != w_ || h != h_ || n != n_ || both != both_) build(w, h, n, both);
  auto t0 = std::chrono::steady_clock::now();

  const size_t plane = size_t(w) * h, img = 3 * plane;
  std::vector<float> in(2 * size_t(n) * img);
  for (int i = 0; i < n; ++i) {
    std::memcpy(in.data() + size_t(i) * img, img1[i].data, img * sizeof(float));
    std::memcpy(in.data() + size_t(n + i) * img, img2[i].data, img * sizeof(float));
  }
  graph_->upload("images", in);
  graph_->run();
  std::vector<float> flow = graph_->read("flow"), occ;
  if (both) occ = graph_->read("occ");
  run_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::vector<FlowPrediction> res(n);
  for (int i = 0; i < n; ++i) {
    FlowPrediction& p = res[i];
    p.w = w;
    p.h = h;
    auto sample = [&](int k, std::vector<float>& f, std::vector<uint8_t>& m) {
      f.assign(flow.begin() + 2 * plane * k, flow.begin() + 2 * plane * (k + 1));
      if (outputs == Outputs::kFlow) return;  // no mask asked for (none built without V_b)
      m.resize(plane);
      for (size_t j = 0; j < plane; ++j) m[j] = occ[plane * k + j] > 0.5f ? 1 : 0;
    };
    sample(i, p.flow, p.occ);
    if (backward) sample(n + i, p.flow_b, p.occ_b);
  }
  return res;
}

}  // namespace occ::net

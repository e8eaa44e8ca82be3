#include "net/model.h"

#include <fmt/format.h>

#include <cmath>
#include <tuple>

#include "base/rng.h"
#include "engine/nn/nn.h"
#include "net/occlusion.h"

namespace occ::net {

void OccInpFlow::declare(Graph& g) {
  for (const ConvSpec& s : conv_specs(cfg_)) {
    Value w =
        g.parameter(s.name + ".weight", Shape{s.cout, s.cin, s.k, s.k}, {s.cout, s.cin, s.k, s.k});
    Value b = g.parameter(s.name + ".bias", Shape{1, s.cout, 1, 1}, {s.cout});
    convs_[s.name] = {w, b, s};
  }
}

const OccInpFlow::ConvParams& OccInpFlow::conv_params(const std::string& name) const {
  auto it = convs_.find(name);
  if (it == convs_.end()) throw std::logic_error("model: no conv " + name + " (declare() first)");
  return it->second;
}

static ops::Conv2dParams params_of(const ConvSpec& s) {
  return {s.k, s.stride, s.dilation, s.lrelu};
}

Value OccInpFlow::conv(Graph& g, const std::string& name, Value x, Value into) {
  const ConvParams& c = conv_params(name);
  return nn::conv2d(g, x, c.w, c.b, params_of(c.spec), into);
}

Value OccInpFlow::conv(const std::string& name, nn::DenseInput& dense, int c, Value into) {
  const ConvParams& cp = conv_params(name);
  return dense.conv2d(c, cp.w, cp.b, params_of(cp.spec), into);
}

// Dense estimator + dilated context on a preallocated tensor X whose first `c0` channels
// hold the input; returns the final flow (prev + r + r'). X has room for every dense
// output and the 2 channels of the first estimate (cat(x5, U0) is a prefix of X). The
// convs reading prefixes of X share its packed mirror (nn::DenseInput).
Value OccInpFlow::dense_and_context(Graph& g, Value X, int c0, Value prev,
                                    const std::string& prefix, const std::vector<int>& widths,
                                    const std::vector<int>& ctx_widths) {
  nn::DenseInput dense(g, X, ops::Conv2dParams{3, 1, 1, true});
  int c = c0;
  for (size_t t = 0; t < widths.size(); ++t) {
    conv(fmt::format("{}estimator.{}", prefix, t), dense, c, g.slice_channels(X, c, widths[t]));
    c += widths[t];
  }
  Value r = conv(prefix + "estimator.predict", dense, c);
  Value u0 = nn::add(g, prev, r, g.slice_channels(X, c, 2));
  Value y = conv(prefix + "context.0", dense, g.shape(X).c);
  for (size_t t = 1; t < ctx_widths.size(); ++t)
    y = conv(g, fmt::format("{}context.{}", prefix, t), y);
  Value r2 = conv(g, prefix + "context.predict", y);
  return nn::add(g, u0, r2);
}

Value OccInpFlow::appflow_decoder(Graph& g, Value a, const std::string& reduce, Value a_prev) {
  Shape s = g.shape(a);
  int total = 34 + 2;
  for (int w : cfg_.appflow_estimator) total += w;
  Value Y = g.tensor(Shape{s.n, total, s.h, s.w}, "appflow.dense");
  conv(g, reduce, a, g.slice_channels(Y, 0, 32));
  if (a_prev.valid())
    nn::copy_into(g, a_prev, g.slice_channels(Y, 32, 2));
  else
    a_prev = nn::zeros(g, {}, g.slice_channels(Y, 32, 2));
  return dense_and_context(g, Y, 34, a_prev, "appflow.", cfg_.appflow_estimator,
                           cfg_.appflow_context);
}

Value OccInpFlow::appflow(Graph& g, Value x) {
  Shape s = g.shape(x);
  Value a0 = conv(g, "appflow.encoder.1", conv(g, "appflow.encoder.0", x));
  Value a1 = conv(g, "appflow.encoder.3", conv(g, "appflow.encoder.2", a0));
  Value half = appflow_decoder(g, a1, "appflow.reduce.1", {});
  // up2 of a ceil(h/2) map, keeping the first h rows and w columns (SPEC §2.4).
  Value prev = nn::upsample(g, half, 2, s.h, s.w, true);
  return appflow_decoder(g, a0, "appflow.reduce.0", prev);
}

LevelOutputs OccInpFlow::refine(Graph& g, Value U, Value fprime, Value image,
                                const ModelOptions& opt, int level) {
  Shape s = g.shape(U);
  LevelOutputs out;
  out.level = level;
  out.h = s.h;
  out.w = s.w;
  out.U = U;
  out.fprime = fprime;
  out.M = occlusion_masks(g, U, opt.alpha1, opt.alpha2).occ;
  Value in = g.tensor(Shape{s.n, cfg_.appflow_in(), s.h, s.w}, "appflow.input");
  nn::copy_into(g, fprime, g.slice_channels(in, 0, cfg_.nc));
  nn::copy_into(g, image, g.slice_channels(in, cfg_.nc, 3));
  nn::copy_into(g, out.M, g.slice_channels(in, cfg_.nc + 3, 1));
  out.A = nn::multiply(g, appflow(g, in), out.M);  // exactly 0 on visible pixels
  out.V = nn::warp(g, U, out.A);
  return out;
}

ModelOutputs OccInpFlow::forward(Graph& g, Value images, const ModelOptions& opt) {
  if (convs_.empty()) declare(g);
  const Shape in = g.shape(images);
  if (in.c != 3 || in.n % 2 || in.h % 64 || in.w % 64)
    throw std::invalid_argument(fmt::format(
        "model: input must be 2N x 3 x H x W with H, W multiples of 64, got {}", in.str()));
  const int N = in.n / 2;
  if (opt.forward_only && opt.refine)
    throw std::invalid_argument("model: forward_only needs refine off (its masks need V_b)");
  const int D = opt.forward_only ? N : in.n;  // the decoded samples
  ModelOutputs out;

  g.segment("pyramid");
  std::vector<Value> feats;  // level l = 1..6 at index l - 1
  Value x = images;
  for (int l = 0; l < 6; ++l) {
    x = conv(g, fmt::format("pyramid.{}.1", l), conv(g, fmt::format("pyramid.{}.0", l), x));
    feats.push_back(x);
  }
  std::vector<Value> imgs{images};  // the network's own image pyramid (refinement input)
  if (opt.refine)
    for (int l = 1; l <= 6; ++l) imgs.push_back(nn::avgpool2x2(g, imgs.back()));

  Value V;
  Value last_fprime;
  for (int i = 0; i < 5; ++i) {
    const int l = 6 - i, h = in.h >> l, w = in.w >> l;
    g.segment(fmt::format("level{} 1/{}", i, 1 << l));
    Value Fa = feats[l - 1], Fb;
    if (opt.forward_only) {
      Fb = g.slice_batch(Fa, N, N);
      Fa = g.slice_batch(Fa, 0, N);
    } else {
      Fb = g.tensor(g.shape(Fa), "features.swapped");
      nn::copy_into(g, g.slice_batch(Fa, N, N), g.slice_batch(Fb, 0, N));
      nn::copy_into(g, g.slice_batch(Fa, 0, N), g.slice_batch(Fb, N, N));
    }
    Value X = g.tensor(Shape{D, cfg_.estimator_out() + 2, h, w}, "estimator.dense");
    const int nk = cfg_.corr_channels();
    Value Vh;
    if (i == 0)
      Vh = nn::zeros(g, {}, g.slice_channels(X, nk + cfg_.nc, 2));
    else
      Vh = nn::upsample(g, V, 2, h, w, true);
    Value Fw = i == 0 ? Fb : nn::warp(g, Fb, Vh);
    Value Ca = Fa, Cw = Fw;  // the correlation's inputs, normalised (SPEC §2.2 step 3)
    if (cfg_.corr_normalize == ModelConfig::CorrNormalize::kMoments)
      std::tie(Ca, Cw) = nn::moments_norm(g, Fa, Fw);
    nn::correlation(g, Ca, Cw, cfg_.search_radius, true, g.slice_channels(X, 0, nk));
    Value fprime = conv(g, fmt::format("reduce.{}", i), Fa, g.slice_channels(X, nk, cfg_.nc));
    if (i > 0) nn::copy_into(g, Vh, g.slice_channels(X, nk + cfg_.nc, 2));
    Value U = dense_and_context(g, X, cfg_.estimator_in(), Vh, "", cfg_.estimator_widths,
                                cfg_.context_widths);
    if (opt.refine) {
      LevelOutputs lo = refine(g, U, fprime, imgs[l], opt, i);
      V = lo.V;
      out.levels.push_back(lo);
    } else {
      LevelOutputs lo;
      lo.level = i;
      lo.h = h;
      lo.w = w;
      lo.U = lo.V = U;
      lo.fprime = fprime;
      V = U;
      out.levels.push_back(lo);
    }
    last_fprime = fprime;
  }
  g.segment("full resolution");
  Value full = nn::upsample(g, V, 4, in.h, in.w, true);
  if (opt.refine && cfg_.final_refine) {
    Value f = nn::upsample(g, last_fprime, 4, in.h, in.w, false);
    LevelOutputs lo = refine(g, full, f, images, opt, 5);
    out.levels.push_back(lo);
    out.flow = lo.V;
  } else {
    out.flow = full;
  }
  return out;
}

std::map<std::string, std::vector<float>> OccInpFlow::initial_parameters(uint64_t seed) const {
  std::map<std::string, std::vector<float>> p;
  Rng rng(seed);
  for (const ConvSpec& s : conv_specs(cfg_)) {
    double fan_in = double(s.cin) * s.k * s.k;
    double std = std::sqrt(2.0 / ((1.0 + 0.1 * 0.1) * fan_in));
    std::vector<float> w(size_t(s.cout) * s.cin * s.k * s.k);
    for (auto& v : w) v = float(std * rng.normal());
    p[s.name + ".weight"] = std::move(w);
    p[s.name + ".bias"] = std::vector<float>(size_t(s.cout), 0.0f);
  }
  return p;
}

void OccInpFlow::initialize(Graph& g, uint64_t seed, float flow_head_scale) const {
  for (auto& [name, values] : initial_parameters(seed)) {
    if (flow_head_scale != 1.0f && name.find(".predict.") != std::string::npos)
      for (float& v : values) v *= flow_head_scale;
    g.upload(name, values);
  }
}

}  // namespace occ::net

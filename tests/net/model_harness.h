#pragma once
// Shared by the model tests: tiny configurations, one GPU forward (+ backward of a fixed
// linear functional of the flow) with every level's intermediates read back, and the
// same parameters as a reference ParamMap.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "engine/nn/nn.h"
#include "engine/runtime/context.h"
#include "net/layout.h"
#include "net/model.h"
#include "reference/model_ref.h"
#include "tests/common/test_context.h"

namespace occ::net::testing {

inline Context& ctx() {
  return occ::testing::context();
}

// `lite` with every width divided by `div` (at least 2), Nc = nc.
inline ModelConfig tiny_config(int div, int nc, bool final_refine = false) {
  ModelConfig c = ModelConfig::preset_named("lite");
  for (auto* v : {&c.pyramid_channels, &c.estimator_widths, &c.context_widths, &c.appflow_encoder,
                  &c.appflow_estimator, &c.appflow_context})
    for (int& x : *v) x = std::max(2, x / div);
  c.nc = nc;
  c.final_refine = final_refine;
  c.preset = "custom";
  return c;
}

struct GpuLevel {
  int level = 0;
  Shape flow_shape, mask_shape;
  std::vector<float> U, V, M, A;  // M, A: refinement only
};

struct GpuRun {
  Shape flow_shape;
  std::vector<float> flow;
  std::vector<GpuLevel> levels;
  std::map<std::string, std::vector<float>> grads;  // by parameter name, when backward ran
};

// images: 2N x 3 x H x W. coeff (flow-shaped) non-empty: also runs backward of
// mean(flow * coeff) and returns every parameter's gradient.
inline GpuRun run_gpu(const ModelConfig& cfg, const ModelOptions& opt, Shape img_shape,
                      const std::vector<float>& images, uint64_t seed,
                      const std::vector<float>& coeff = {}) {
  Graph g(ctx());
  OccInpFlow model(cfg);
  Value img = g.input("images", img_shape);
  ModelOutputs out = model.forward(g, img, opt);
  g.keep(out.flow, "flow");
  for (const LevelOutputs& lo : out.levels) {
    const std::string k = std::to_string(lo.level);
    g.keep(lo.U, "U" + k);
    if (opt.refine) {
      g.keep(lo.V, "V" + k);
      g.keep(lo.M, "M" + k);
      g.keep(lo.A, "A" + k);
    }
  }
  if (!coeff.empty()) {
    Value c = g.input("coeff", g.shape(out.flow));
    g.backward(nn::mean(g, nn::multiply(g, out.flow, c)));
  }
  g.compile();
  model.initialize(g, seed);
  g.upload("images", images);
  if (!coeff.empty()) g.upload("coeff", coeff);
  g.run();

  GpuRun r;
  r.flow_shape = g.shape(out.flow);
  r.flow = g.read("flow");
  for (const LevelOutputs& lo : out.levels) {
    const std::string k = std::to_string(lo.level);
    GpuLevel l;
    l.level = lo.level;
    l.flow_shape = g.shape(lo.U);
    l.U = g.read("U" + k);
    if (opt.refine) {
      l.mask_shape = g.shape(lo.M);
      l.V = g.read("V" + k);
      l.M = g.read("M" + k);
      l.A = g.read("A" + k);
    } else {
      l.V = l.U;
    }
    r.levels.push_back(std::move(l));
  }
  if (!coeff.empty())
    for (const auto& p : g.parameters()) r.grads[p.name] = g.read_grad(p.value);
  return r;
}

// The model's initial parameters (seed) as reference tensors: weights {cout, cin, k, k},
// biases {1, cout, 1, 1}.
inline ref::ParamMap reference_params(const ModelConfig& cfg, uint64_t seed) {
  OccInpFlow model(cfg);
  auto values = model.initial_parameters(seed);
  ref::ParamMap p;
  for (const ConvSpec& s : conv_specs(cfg)) {
    p[s.name + ".weight"] =
        ref::RefTensor::from_float(Shape{s.cout, s.cin, s.k, s.k}, values.at(s.name + ".weight"));
    p[s.name + ".bias"] =
        ref::RefTensor::from_float(Shape{1, s.cout, 1, 1}, values.at(s.name + ".bias"));
  }
  return p;
}

inline ref::ModelRefOptions reference_options(const ModelConfig& cfg, const ModelOptions& opt) {
  ref::ModelRefOptions o;
  o.refine = opt.refine;
  o.final_refine = cfg.final_refine;
  o.corr_normalize = cfg.corr_normalize == ModelConfig::CorrNormalize::kMoments;
  o.search_radius = cfg.search_radius;
  o.context_dilations = cfg.context_dilations;
  o.alpha1 = opt.alpha1;
  o.alpha2 = opt.alpha2;
  return o;
}

// Flow and every level's U, V (and A with refinement) against the reference: each
// max|got - want| / max|want| < tol. Returns the worst.
inline double compare_outputs(const GpuRun& gpu, const ref::ModelRefOutputs& want, double tol) {
  double worst = 0;
  auto cmp = [&](const std::vector<float>& got, const ref::RefTensor& w, const std::string& what) {
    ASSERT_EQ(got.size(), w.d.size()) << what;
    const double e = ref::rel_error(got, w.d);
    worst = std::max(worst, e);
    EXPECT_LT(e, tol) << what;
  };
  cmp(gpu.flow, want.flow, "flow");
  EXPECT_EQ(gpu.levels.size(), want.levels.size());
  for (size_t k = 0; k < gpu.levels.size() && k < want.levels.size(); ++k) {
    const std::string lv = "level " + std::to_string(gpu.levels[k].level);
    EXPECT_EQ(gpu.levels[k].level, want.levels[k].level);
    cmp(gpu.levels[k].U, want.levels[k].U, lv + " U");
    cmp(gpu.levels[k].V, want.levels[k].V, lv + " V");
    if (!gpu.levels[k].A.empty()) cmp(gpu.levels[k].A, want.levels[k].A, lv + " A");
  }
  return worst;
}

// The GPU run's masks as the reference's held masks (index = block level).
inline std::vector<ref::RefTensor> gpu_masks(const GpuRun& run) {
  std::vector<ref::RefTensor> m;
  for (const GpuLevel& l : run.levels) {
    if (m.size() <= size_t(l.level)) m.resize(size_t(l.level) + 1);
    if (!l.M.empty()) m[size_t(l.level)] = ref::RefTensor::from_float(l.mask_shape, l.M);
  }
  return m;
}

}  // namespace occ::net::testing

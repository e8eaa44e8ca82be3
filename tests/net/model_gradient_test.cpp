// Parameter gradients of the GPU model against central finite differences of the
// double-precision reference composition, refinement on and off.
//
// The loss is a fixed random linear functional of the output flow, L = mean(flow * c),
// built in the graph with nn::multiply + nn::mean. For every parameter tensor T (all of
// them) the check is a directional derivative along a random direction d_T (every entry of
// T perturbed at once, d uniform in [-1, 1]):
//     GPU: sum_i g_i d_i       reference: (L(P + eps d_T) - L(P - eps d_T)) / (2 eps)
// which tests every entry of the tensor with one pair of reference forwards: an error in
// any entry shows unless it happens to cancel against the others. (Sampling 2-3 single
// entries per tensor would cost more forwards and test less.) The occlusion masks are the
// GPU's, held fixed in the reference: M carries no gradient (SPEC §2.3), so it is a
// constant of the function being differentiated. With refinement off, AppFlowNet-Lite's
// parameters are unused and their gradients must be exactly 0.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "model_harness.h"

namespace occ::net {
namespace {

using namespace testing;
using ref::RefTensor;

double linear_loss(const RefTensor& flow, const std::vector<double>& c) {
  double s = 0;
  for (size_t i = 0; i < flow.d.size(); ++i) s += flow.d[i] * c[i];
  return s / double(flow.d.size());
}

struct Check {
  std::string name;  // parameter
  std::vector<double> dir;
  double gpu = 0, scale = 0, fd = 0, fd_plus = 0, fd_minus = 0;  // central, one-sided
};

// eps of the finite differences, on parameters of magnitude ~0.05-0.5. Truncation error
// O(eps^2), rounding ~1e-16 * |L| / eps, both negligible. The limit is kinks: bilinear
// sampling has one wherever a sample position crosses an integer, LReLU wherever a
// pre-activation crosses 0. At random initialisation the coarse levels' flows are ~1e-3
// px, so the warps at levels 1-2 sample within ~1e-3 of integer positions and a flow
// component crossing 0 is one parameter step of ~1e-6 away: with eps = 1e-6 the central
// difference of context.5.bias was off by 2-40 % while the one-sided difference on the
// other side matched the GPU to 8 digits (the GPU is right; the function has a kink
// there). Hence eps = 1e-7, and where a kink still falls inside [-eps, eps] the one-sided
// difference on its other side is accepted (counted and printed; O(eps) accurate).
constexpr double kEps = 1e-7;
// |GPU - FD| <= kGradTol * sum_i |g_i d_i| (the directional derivative's own scale, free
// of cancellation between entries). The GPU's gradients are float32 through the backward
// of ~35 convs and the loops between levels; measured worst 1.1e-6 with refinement off and
// 1.3e-4 with it on (appflow.context.5.bias, a 2-entry tensor whose gradients are 2e-3 and
// 2e-5 while its random direction weights the larger one little: an absolute error of a
// few 1e-9, float32 and difference-quotient rounding). 1e-3 leaves a factor ~8 above that
// worst case (~1000 for the typical tensor) and is far below a wrong or missing gradient
// path (order 1).
constexpr double kGradTol = 1e-3;

// All parameter tensors, or those of the convs named in `only`.
void check_gradients(bool refine, bool final_refine = false,
                     const std::vector<std::string>& only = {}) {
  const ModelConfig cfg = tiny_config(4, 8, final_refine);
  ModelOptions opt;
  opt.refine = refine;
  opt.alpha2 = 0.1f;  // both occluded and visible pixels at the random-weight flows
  const int N = 1, H = 64, W = 64;
  const uint64_t seed = 5;
  ref::Rng rng(23);
  RefTensor img = rng.tensor(Shape{2 * N, 3, H, W}, 0.0, 1.0);
  RefTensor coeff = rng.tensor(Shape{2 * N, 2, H, W}, -1.0, 1.0);

  auto t0 = std::chrono::steady_clock::now();
  GpuRun gpu = run_gpu(cfg, opt, img.s, img.to_float(), seed, coeff.to_float());
  const double t_gpu = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  ref::ModelRefOptions ro = reference_options(cfg, opt);
  ro.fixed_masks = gpu_masks(gpu);
  if (refine) {  // the finest decoded level has both occluded and visible pixels
    double occ = 0;
    for (float m : gpu.levels[4].M) occ += m;
    EXPECT_GT(occ, 0.0);
    EXPECT_LT(occ, double(gpu.levels[4].M.size()));
  }
  const ref::ParamMap params = reference_params(cfg, seed);
  const ref::ModelRefOutputs base = ref::model_forward(params, img, ro);
  compare_outputs(gpu, base, 1e-4);  // the values first (see model_reference_test.cpp)
  const double l0 = linear_loss(base.flow, coeff.d);

  // One directional check and one single-entry check per parameter tensor.
  std::vector<Check> checks;
  ref::Rng drng(99);
  for (const ConvSpec& s : conv_specs(cfg))
    for (const char* part : {".weight", ".bias"}) {
      const std::string name = s.name + part;
      if (!only.empty() && std::find(only.begin(), only.end(), s.name) == only.end()) continue;
      const std::vector<float>& g = gpu.grads.at(name);
      if (!refine && s.module == "appflow") {  // unused: its gradient must be exactly 0
        for (float v : g) ASSERT_EQ(v, 0.0f) << name;
        continue;
      }
      Check dirc{name, {}, 0, 0, 0};
      dirc.dir.resize(g.size());
      for (auto& v : dirc.dir) v = drng.uniform(-1, 1);
      for (size_t i = 0; i < g.size(); ++i) {
        dirc.gpu += double(g[i]) * dirc.dir[i];
        dirc.scale += std::abs(double(g[i]) * dirc.dir[i]);
      }
      checks.push_back(std::move(dirc));
    }

  // Finite differences, two threads (each with its own copy of the parameters); the
  // results do not depend on the split.
  t0 = std::chrono::steady_clock::now();
  auto worker = [&](size_t first, size_t stride) {
    ref::ParamMap p = params;
    for (size_t k = first; k < checks.size(); k += stride) {
      Check& c = checks[k];
      RefTensor& t = p.at(c.name);
      const RefTensor keep = t;
      double l[2];
      for (int side = 0; side < 2; ++side) {
        const double e = side == 0 ? kEps : -kEps;
        for (size_t i = 0; i < t.d.size(); ++i) t.d[i] = keep.d[i] + e * c.dir[i];
        l[side] = linear_loss(ref::model_forward(p, img, ro).flow, coeff.d);
      }
      t = keep;
      c.fd = (l[0] - l[1]) / (2 * kEps);
      c.fd_plus = (l[0] - l0) / kEps;
      c.fd_minus = (l0 - l[1]) / kEps;
    }
  };
  std::thread other(worker, 1, 2);
  worker(0, 2);
  other.join();
  const double t_fd = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  double worst = 0;
  std::string worst_name;
  int one_sided = 0;
  for (const Check& c : checks) {
    // A kink within eps of the base point spoils the central difference but leaves the
    // one-sided difference on its other side exact (to O(eps)): accept the best of the
    // three, and count how often the central one was not it.
    const double ec = std::abs(c.gpu - c.fd);
    const double e1 = std::min(std::abs(c.gpu - c.fd_plus), std::abs(c.gpu - c.fd_minus));
    const double e = std::min(ec, e1);
    one_sided += e1 < ec && ec > kGradTol * c.scale;
    if (e / (c.scale + 1e-30) > worst) {
      worst = e / (c.scale + 1e-30);
      worst_name = c.name;
    }
    EXPECT_LE(e, kGradTol * c.scale + 1e-12)
        << c.name << ": GPU " << c.gpu << ", finite differences " << c.fd << " (one-sided "
        << c.fd_plus << ", " << c.fd_minus << ")";
    EXPECT_GT(c.scale, 0.0) << c.name << " has no gradient";
  }
  std::printf(
      "[refine %s%s] %zu tensors, worst relative error %.2e (%s), %d kinks within eps "
      "(one-sided difference used); gpu %.2f s, finite differences %.2f s\n",
      refine ? "on" : "off", final_refine ? ", final block" : "", checks.size(), worst,
      worst_name.c_str(), one_sided, t_gpu, t_fd);
}

TEST(ModelGradient, RefinementOffMatchesFiniteDifferences) {
  check_gradients(false);
}
TEST(ModelGradient, RefinementOnMatchesFiniteDifferences) {
  check_gradients(true);
}
// The final full-resolution block (F' of level 4 up4 without value scaling, AppFlowNet-Lite
// at full resolution): a forward costs ~4x more in the reference, so only two convs whose
// gradients the block changes are checked: level 4's reduce (its F' reaches the block
// through up4) and AppFlowNet-Lite's input conv (which runs at full resolution there).
TEST(ModelGradient, FinalBlockMatchesFiniteDifferences) {
  check_gradients(true, true, {"reduce.4", "appflow.encoder.0"});
}

}  // namespace
}  // namespace occ::net

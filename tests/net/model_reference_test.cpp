// The GPU model (net/model.cpp) against the double-precision reference composition
// (reference/model_ref.cpp) on tiny configurations: forward values of the flow and of every
// level's U, V and A, and the occlusion masks M (refinement off, on, and on with the final
// full-resolution block). Gradients: model_gradient_test.cpp.
//
// Occlusion masks are a threshold compare, so float32 and double may fall on different
// sides of it where |lhs - rhs| is tiny. The GPU's masks are read back and held fixed in the
// reference (ModelRefOptions::fixed_masks); the reference's own mask (computed from its U)
// must agree with the GPU's everywhere except at such near-ties.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "model_harness.h"

namespace occ::net {
namespace {

using namespace testing;
using ref::RefTensor;

// Frames in [0, 1], float-representable: 2N x 3 x H x W = [I1; I2], I2 a shifted,
// re-noised copy of a smooth random pattern of I1, so both directions see structure.
RefTensor test_images(int N, int H, int W, uint64_t seed) {
  ref::Rng rng(seed);
  RefTensor img(Shape{2 * N, 3, H, W});
  for (int n = 0; n < N; ++n) {
    double fx[4], fy[4], ph[4], amp[4];
    for (int k = 0; k < 4; ++k) {
      fx[k] = rng.uniform(0.05, 0.4);
      fy[k] = rng.uniform(0.05, 0.4);
      ph[k] = rng.uniform(0, 6.28);
      amp[k] = rng.uniform(0.05, 0.15);
    }
    auto pattern = [&](int c, double x, double y) {
      double v = 0.5;
      for (int k = 0; k < 4; ++k) v += amp[k] * std::sin(fx[k] * x + fy[k] * y + ph[k] + c);
      return v;
    };
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          img.at(n, c, y, x) =
              float(std::clamp(pattern(c, x, y) + rng.uniform(-0.1, 0.1), 0.0, 1.0));
          img.at(N + n, c, y, x) =
              float(std::clamp(pattern(c, x - 2.5, y + 1.5) + rng.uniform(-0.1, 0.1), 0.0, 1.0));
        }
  }
  return img;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Where the GPU's mask differs from the one the reference computes from its own U, the
// compare must be a near-tie: |lhs - rhs| <= margin (pixels of flow). Returns the number
// of such flips.
int check_masks(const GpuRun& run, const ref::ModelRefOutputs& want, double margin) {
  int flips = 0;
  for (size_t k = 0; k < run.levels.size(); ++k) {
    const GpuLevel& g = run.levels[k];
    if (g.M.empty()) continue;
    const ref::OcclusionRef& o = want.levels[k].occ;
    for (size_t i = 0; i < g.M.size(); ++i) {
      if (double(g.M[i]) == o.occ.d[i]) continue;
      ++flips;
      EXPECT_LE(std::abs(o.lhs.d[i] - o.rhs.d[i]), margin)
          << "level " << g.level << " pixel " << i << ": GPU mask " << g.M[i] << ", reference "
          << o.occ.d[i] << " with lhs " << o.lhs.d[i] << " rhs " << o.rhs.d[i];
    }
  }
  return flips;
}

struct ForwardCase {
  const char* name;
  int div, nc, N, H, W;
  bool refine, final_refine;
};

// Tolerances. Float32 through ~35 convolutions (fan-in up to ~1900), correlations and
// warps: each op adds a relative rounding error of order sqrt(K) * 6e-8 ~ 3e-6 of its
// output scale; errors add up over the depth of the net and the 5 levels (which feed each
// other through up2 and the warp), to ~1e-5 of the flow's scale at worst. We measure
// ~1.5e-6 (printed below); kValueTol = 1e-4 leaves a factor ~50 and is still far below
// any structural mistake (a wrong tap, channel order, crop or scale shows as >= 1e-2).
constexpr double kValueTol = 1e-4;
// Near-tie margin for the mask compare, in pixels of flow: ~100x the float32 error of U.
constexpr double kTieMargin = 1e-3;

class ModelForward : public ::testing::TestWithParam<ForwardCase> {};

TEST_P(ModelForward, MatchesTheReferenceComposition) {
  const ForwardCase& fc = GetParam();
  const ModelConfig cfg = tiny_config(fc.div, fc.nc, fc.final_refine);
  ModelOptions opt;
  opt.refine = fc.refine;
  const uint64_t seed = 7;
  RefTensor img = test_images(fc.N, fc.H, fc.W, 11);

  auto t0 = std::chrono::steady_clock::now();
  GpuRun gpu = run_gpu(cfg, opt, img.s, img.to_float(), seed);
  const double t_gpu = seconds_since(t0);

  ref::ModelRefOptions ro = reference_options(cfg, opt);
  ro.fixed_masks = gpu_masks(gpu);
  t0 = std::chrono::steady_clock::now();
  ref::ModelRefOutputs want = ref::model_forward(reference_params(cfg, seed), img, ro);
  const double t_ref = seconds_since(t0);

  ASSERT_EQ(gpu.levels.size(), size_t(fc.refine && fc.final_refine ? 6 : 5));
  const double worst = compare_outputs(gpu, want, kValueTol);
  int occluded = 0, visible = 0;
  for (const GpuLevel& l : gpu.levels)
    for (float m : l.M) (m > 0.5f ? occluded : visible)++;
  const int flips = fc.refine ? check_masks(gpu, want, kTieMargin) : 0;
  if (fc.refine) {
    // The refinement must have done something: both kinds of pixel, and V != U.
    EXPECT_GT(occluded, 0);
    EXPECT_GT(visible, 0);
    EXPECT_GT(ref::rel_error(gpu.levels.back().V, want.levels.back().U.d), 1e-3);
  }
  std::printf(
      "[%s] worst rel error %.2e, %d occluded / %d visible, %d mask flips on "
      "near-ties; gpu %.2f s, reference %.2f s\n",
      fc.name, worst, occluded, visible, flips, t_gpu, t_ref);
}

INSTANTIATE_TEST_SUITE_P(
    Tiny, ModelForward,
    ::testing::Values(ForwardCase{"refine off", 2, 16, 1, 64, 128, false, false},
                      // 64 x 192: level 0 is 1 x 3, so AppFlowNet-Lite's 1/2 branch is 1 x 2 and
                      // its up2 is cropped from 2 x 4 (the odd-size rule, SPEC §2.4).
                      ForwardCase{"refine on", 2, 16, 1, 64, 192, true, false},
                      ForwardCase{"refine on, final block, N 2", 4, 8, 2, 64, 64, true, true}),
    [](const auto& info) {
      std::string s = info.param.name;
      for (char& c : s)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return s;
    });

}  // namespace
}  // namespace occ::net

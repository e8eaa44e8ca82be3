// The model builds, compiles and runs forward + backward on a tiny configuration; both
// directions are exact mirror images (shared weights): swapping the frames swaps V_f, V_b.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "engine/nn/nn.h"
#include "engine/runtime/context.h"
#include "net/model.h"
#include "reference/ref_tensor.h"
#include "tests/common/test_context.h"

namespace occ::net {
namespace {

Context& ctx() {
  return occ::testing::context();
}

ModelConfig tiny() {
  ModelConfig c = ModelConfig::preset_named("lite");
  for (auto* v : {&c.pyramid_channels, &c.estimator_widths, &c.context_widths, &c.appflow_encoder,
                  &c.appflow_estimator, &c.appflow_context})
    for (int& x : *v) x = std::max(2, x / 2);
  c.nc = 16;
  c.preset = "custom";
  return c;
}

TEST(Model, SwappingFramesSwapsTheFlows) {
  for (bool refine : {false, true}) {
    Graph g(ctx());
    OccInpFlow model(tiny());
    const int N = 1, H = 64, W = 128;
    Value img = g.input("images", {2 * N, 3, H, W});
    ModelOutputs out = model.forward(g, img, {refine});
    g.keep(out.flow, "flow");
    g.backward(nn::mean(g, out.flow));
    g.compile();
    model.initialize(g, 42);
    ref::Rng rng(3);
    std::vector<float> a(3 * H * W), b(3 * H * W);
    for (auto& v : a) v = float(rng.uniform(0, 1));
    for (auto& v : b) v = float(rng.uniform(0, 1));
    std::vector<float> ab(a), ba(b);
    ab.insert(ab.end(), b.begin(), b.end());
    ba.insert(ba.end(), a.begin(), a.end());
    g.upload("images", ab);
    g.run();
    auto f1 = g.read("flow");
    g.upload("images", ba);
    g.run();
    auto f2 = g.read("flow");
    size_t half = f1.size() / 2;
    bool finite = true;
    for (float v : f1) finite = finite && std::isfinite(v);
    EXPECT_TRUE(finite);
    EXPECT_EQ(std::memcmp(f1.data(), f2.data() + half, 4 * half), 0) << "refine " << refine;
    EXPECT_EQ(std::memcmp(f1.data() + half, f2.data(), 4 * half), 0) << "refine " << refine;
    EXPECT_TRUE(g.last_step_finite());
    EXPECT_GT(g.last_grad_norm(), 0.0);
  }
}

}  // namespace
}  // namespace occ::net

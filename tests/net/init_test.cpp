// Initialisation (SPEC §2.5): Kaiming-normal conv weights for fan-in with LReLU slope 0.1,
// std = sqrt(2 / ((1 + 0.1^2) * fan_in)), zero biases, one network per seed.
#include <gtest/gtest.h>

#include <cmath>

#include "model_harness.h"

namespace occ::net {
namespace {

using namespace testing;

TEST(Init, KaimingStdPerLayerZeroBiasesNormal) {
  const ModelConfig cfg = ModelConfig::preset_named("paper");
  OccInpFlow model(cfg);
  const auto p = model.initial_parameters(1234);
  size_t within1 = 0, total = 0;
  for (const ConvSpec& s : conv_specs(cfg)) {
    const std::vector<float>& w = p.at(s.name + ".weight");
    const std::vector<float>& b = p.at(s.name + ".bias");
    ASSERT_EQ(w.size(), size_t(s.cout) * s.cin * s.k * s.k) << s.name;
    ASSERT_EQ(b.size(), size_t(s.cout)) << s.name;
    for (float v : b) EXPECT_EQ(v, 0.0f) << s.name;
    const double fan_in = double(s.cin) * s.k * s.k;
    const double want = std::sqrt(2.0 / ((1.0 + 0.01) * fan_in));
    double sum = 0, sq = 0;
    for (float v : w) {
      sum += v;
      sq += double(v) * v;
      within1 += std::abs(v) < want;
    }
    total += w.size();
    const double n = double(w.size());
    // The sample RMS about the known mean 0 has relative standard error 1/sqrt(2n), the
    // sample mean std/sqrt(n): 5 standard errors each.
    EXPECT_NEAR(std::sqrt(sq / n) / want, 1.0, 5.0 / std::sqrt(2 * n)) << s.name;
    EXPECT_NEAR(sum / n, 0.0, 5.0 * want / std::sqrt(n)) << s.name;
  }
  // Normal, not merely the right variance: P(|z| < 1) = 0.6827 (0.577 for a uniform),
  // pooled over all 5.3 M weights (standard error 2e-4).
  const double frac = double(within1) / double(total);
  EXPECT_NEAR(frac, 0.6827, 0.002);
}

TEST(Init, OneSeedOneNetwork) {
  const ModelConfig cfg = tiny_config(2, 16);
  OccInpFlow model(cfg);
  const auto a = model.initial_parameters(42), b = model.initial_parameters(42),
             c = model.initial_parameters(43);
  ASSERT_EQ(a.size(), conv_specs(cfg).size() * 2);
  EXPECT_EQ(a, b);
  for (const auto& [name, v] : a) {
    if (name.find(".bias") != std::string::npos) continue;
    size_t same = 0;
    for (size_t i = 0; i < v.size(); ++i) same += v[i] == c.at(name)[i];
    EXPECT_EQ(same, 0u) << name << ": seeds 42 and 43 share weights";
  }
  // initialize() puts exactly these values into the graph's parameters.
  Graph g(ctx());
  Value img = g.input("images", {2, 3, 64, 64});
  OccInpFlow m2(cfg);
  m2.forward(g, img, {});
  g.compile();
  m2.initialize(g, 42);
  for (const auto& [name, v] : a) EXPECT_EQ(g.read(name), v) << name;
  // flow_head_scale (TrainConfig::flow_head_init_scale) scales the *.predict convs only.
  m2.initialize(g, 42, 0.25f);
  size_t heads = 0;
  for (const auto& [name, v] : a) {
    std::vector<float> want = v;
    if (name.find(".predict.") != std::string::npos) {
      ++heads;
      for (float& x : want) x *= 0.25f;
    }
    EXPECT_EQ(g.read(name), want) << name;
  }
  EXPECT_GE(heads, 4u);  // weights and biases of the estimator's and the context's heads
}

}  // namespace
}  // namespace occ::net

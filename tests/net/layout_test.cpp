// SPEC §2.5 parameter counts and §8 names; presets and config JSON.
#include "net/layout.h"

#include <gtest/gtest.h>

#include <set>

#include "net/config.h"

namespace occ::net {
namespace {

TEST(Layout, PaperParameterCountsMatchTheSpec) {
  auto c = ModelConfig::preset_named("paper");
  std::map<std::string, int64_t> m;
  for (auto& x : parameter_counts(c)) m[x.module] = x.params;
  EXPECT_EQ(m["pyramid"], 1040744);
  EXPECT_EQ(m["reduce"], 16672);
  EXPECT_EQ(m["estimator"], 1165464);
  EXPECT_EQ(m["context"], 1131266);
  EXPECT_EQ(m["pyramid"] + m["reduce"] + m["estimator"] + m["context"], 3354146);
  EXPECT_EQ(m["appflow"], 1953576);
  EXPECT_EQ(total_parameters(c), 5307722);
}

TEST(Layout, NamesFollowSpecSection8) {
  auto specs = conv_specs(ModelConfig::preset_named("paper"));
  std::set<std::string> names;
  for (auto& s : specs) EXPECT_TRUE(names.insert(s.name).second) << "duplicate " << s.name;
  for (const char* n :
       {"pyramid.0.0", "pyramid.5.1", "reduce.0", "reduce.4", "estimator.0", "estimator.4",
        "estimator.predict", "context.0", "context.5", "context.predict", "appflow.encoder.0",
        "appflow.encoder.3", "appflow.reduce.0", "appflow.reduce.1", "appflow.estimator.4",
        "appflow.estimator.predict", "appflow.context.5", "appflow.context.predict"})
    EXPECT_TRUE(names.count(n)) << n;
  EXPECT_EQ(names.size(), 12u + 5 + 6 + 7 + 4 + 2 + 6 + 7);
  // Level i = 0 of the decoder is 1/64: reduce.0 reads the 196-channel level 6.
  for (auto& s : specs)
    if (s.name == "reduce.0") {
      EXPECT_EQ(s.cin, 196);
    }
}

TEST(Config, JsonRoundTripAndErrors) {
  auto lite = ModelConfig::preset_named("lite");
  auto j = lite.to_json();
  j["preset"] = "lite";
  auto back = ModelConfig::from_json(j);
  EXPECT_EQ(back.to_json(), lite.to_json());
  EXPECT_EQ(back.preset, "lite");
  j["nc"] = 16;
  EXPECT_EQ(ModelConfig::from_json(j).preset, "custom");
  auto expect_error = [](nlohmann::json bad, const std::string& needle) {
    try {
      ModelConfig::from_json(bad);
      ADD_FAILURE() << needle;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error({{"estimator_widths", {1, 2}}}, "estimator_widths");
  expect_error({{"nc", "wide"}}, "nc");
  expect_error({{"widths", 3}}, "widths");
  expect_error({{"preset", "huge"}}, "huge");
}

TEST(Layout, ForwardCostIsPlausible) {
  auto c = ModelConfig::preset_named("paper");
  double g = forward_gflop(c, 320, 320);
  // The backbone alone is ~80 GFLOP; the full-resolution AppFlowNet-Lite (482-channel
  // dense block at 320 x 320, both directions) dominates with final_refine on.
  double backbone = forward_gflop(c, 320, 320, {false});
  EXPECT_GT(backbone, 50.0);
  EXPECT_LT(backbone, 120.0);
  EXPECT_GT(g, 900.0);
  EXPECT_LT(g, 1400.0);
  EXPECT_LT(forward_gflop(c, 320, 320, {false}), g);
  EXPECT_NEAR(forward_gflop(c, 300, 310), g, 1e-9);  // padded to 320 x 320 first
}

// SPEC §2.2 step 3: both presets normalise; a user's config inherits its preset's value; a
// config stored before the field existed means `none`, and the loader is told so.
TEST(Config, CorrNormalize) {
  using CN = ModelConfig::CorrNormalize;
  EXPECT_EQ(ModelConfig::preset_named("paper").corr_normalize, CN::kMoments);
  EXPECT_EQ(ModelConfig::preset_named("lite").corr_normalize, CN::kMoments);
  nlohmann::json j = ModelConfig::preset_named("lite").to_json();
  EXPECT_EQ(j["corr_normalize"], "moments");
  j.erase("corr_normalize");
  j["preset"] = "lite";
  EXPECT_EQ(ModelConfig::from_json(j).corr_normalize, CN::kMoments);
  bool defaulted = false;
  const ModelConfig old = ModelConfig::from_stored_json(j, &defaulted);
  EXPECT_TRUE(defaulted);
  EXPECT_EQ(old.corr_normalize, CN::kNone);
  EXPECT_EQ(old.preset, "custom");  // differs from the preset now
  j["corr_normalize"] = "none";
  EXPECT_EQ(ModelConfig::from_stored_json(j, &defaulted).corr_normalize, CN::kNone);
  EXPECT_FALSE(defaulted);
  j["corr_normalize"] = "layer";
  EXPECT_THROW(ModelConfig::from_json(j), ConfigError);
  j["corr_normalize"] = true;
  EXPECT_THROW(ModelConfig::from_json(j), ConfigError);
}

}  // namespace
}  // namespace occ::net

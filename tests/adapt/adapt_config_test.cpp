// The adaptation recipe (train/adapt_config.h): its crop policy and its JSON, read as
// strictly as the training config.
#include "train/adapt_config.h"

#include <gtest/gtest.h>

#include "net/config.h"

namespace occ::train {
namespace {

TEST(AdaptCrop, IsTheWholeFrameWhereItFits) {
  const AdaptCrop c = adapt_crop(584, 388, 576 * 384);
  EXPECT_TRUE(c.whole);
  EXPECT_EQ(c.w, 576);
  EXPECT_EQ(c.h, 384);
  // Below one 64 x 64 tile the crop is 64 (the loader scales such frames up).
  const AdaptCrop t = adapt_crop(50, 40, 576 * 384);
  EXPECT_TRUE(t.whole);
  EXPECT_EQ(t.w, 64);
  EXPECT_EQ(t.h, 64);
}

TEST(AdaptCrop, IsRandomCropsOfTheBudgetInTheFramesAspectElsewhere) {
  for (const auto& [w, h, budget] : {std::tuple{1242, 375, 576 * 384},
                                     {1024, 436, 320 * 320},
                                     {3840, 2160, 576 * 384},
                                     {584, 388, 100000},
                                     {4000, 70, 8192}}) {
    const AdaptCrop c = adapt_crop(w, h, budget);
    SCOPED_TRACE(::testing::Message()
                 << w << "x" << h << " budget " << budget << " -> " << c.w << "x" << c.h);
    EXPECT_FALSE(c.whole);
    EXPECT_EQ(c.w % 64, 0);
    EXPECT_EQ(c.h % 64, 0);
    EXPECT_LE(c.w, std::max(64, w / 64 * 64));
    EXPECT_LE(c.h, std::max(64, h / 64 * 64));
    EXPECT_LE(int64_t(c.w) * c.h, budget);
    // Not needlessly small: within one 64-pixel row or column of the budget.
    EXPECT_GT(int64_t(c.w + 64) * (c.h + 64), budget);
  }
  // The aspect follows the frame's: KITTI's crops are wider than tall.
  const AdaptCrop k = adapt_crop(1242, 375, 576 * 384);
  EXPECT_GT(k.w, 2 * k.h);
}

TEST(AdaptConfigJson, RoundTripsAndOverlays) {
  AdaptConfig a;
  a.steps = 77;
  a.lr = 1e-4f;
  a.refine = true;
  a.augment.hflip = true;
  a.early_stop.window = 10;
  EXPECT_TRUE(a.to_json()["lambdas"].is_null());  // unset: the model's own
  EXPECT_EQ(AdaptConfig::from_json(a.to_json()).to_json(), a.to_json());
  a.lambdas = Lambdas{};
  EXPECT_FALSE(a.to_json()["lambdas"].contains("smooth_edge"));  // SPEC's L_s: not written
  EXPECT_FALSE(a.to_json()["lambdas"].contains("multiscale"));   // nor the multi-scale term
  a.lambdas->smooth_edge = 10.0f;
  a.lambdas->multiscale = 0.25f;
  const AdaptConfig b = AdaptConfig::from_json(a.to_json());
  EXPECT_EQ(b.to_json(), a.to_json());
  ASSERT_TRUE(b.lambdas.has_value());
  EXPECT_FLOAT_EQ(b.lambdas->smooth_edge, 10.0f);
  EXPECT_FLOAT_EQ(b.lambdas->multiscale, 0.25f);
  const AdaptConfig c = AdaptConfig::from_json({{"lr", 5e-4}, {"refine", nullptr}});
  EXPECT_FLOAT_EQ(c.lr, 5e-4f);
  EXPECT_FALSE(c.refine.has_value());
  EXPECT_FALSE(c.lambdas.has_value());
  EXPECT_EQ(c.steps, AdaptConfig{}.steps);
  // A lambdas object's missing fields are SPEC's, whatever the base held; null unsets them.
  const AdaptConfig d = AdaptConfig::from_json({{"lambdas", {{"photo", 0.1}}}}, b);
  ASSERT_TRUE(d.lambdas.has_value());
  EXPECT_FLOAT_EQ(d.lambdas->photo, 0.1f);
  EXPECT_FLOAT_EQ(d.lambdas->census, Lambdas{}.census);
  EXPECT_FLOAT_EQ(d.lambdas->smooth_edge, 0.0f);
  EXPECT_FALSE(AdaptConfig::from_json({{"lambdas", nullptr}}, b).lambdas.has_value());
}

void expect_error(const nlohmann::json& j, const std::string& message) {
  try {
    AdaptConfig::from_json(j);
    ADD_FAILURE() << j.dump() << " was accepted";
  } catch (const net::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(message), std::string::npos)
        << j.dump() << ": " << e.what();
  }
}

TEST(AdaptConfigJson, RefusesBadFieldsByName) {
  expect_error({{"colour", 1}}, "unknown config field 'adapt.colour'");
  expect_error({{"steps", 1.5}}, "'adapt.steps' must be an integer");
  expect_error({{"steps", -1}}, "'adapt.steps' must be 0..1000000");
  expect_error({{"lr", true}}, "'adapt.lr' must be a finite number");
  expect_error({{"lr", 2}}, "'adapt.lr' must be in [0, 1]");
  expect_error({{"lr_schedule", "linear"}}, "'adapt.lr_schedule' must be");
  expect_error({{"batch", 0}}, "'adapt.batch' must be 1..64");
  expect_error({{"max_crop_pixels", 100}}, "'adapt.max_crop_pixels' must be at least 4096");
  expect_error({{"augment", {{"hue", 3}}}}, "'adapt.augment'");
  expect_error({{"augment", {{"flip", true}}}}, "unknown config field 'adapt.augment.flip'");
  expect_error({{"lambdas", {{"smooth", -1}}}}, "'adapt.lambdas' must all be >= 0");
  expect_error({{"lambdas", {{"smooth_edge", -1}}}}, "'adapt.lambdas' must all be >= 0");
  expect_error({{"lambdas", {{"smooth_edge", "10"}}}}, "'adapt.lambdas.smooth_edge'");
  expect_error({{"lambdas", {{"multiscale", -0.5}}}}, "'adapt.lambdas' must all be >= 0");
  expect_error({{"early_stop", {{"window", 0}}}}, "'adapt.early_stop.window' must be 1..100000");
  expect_error({{"early_stop", {{"min_fall", 1.0}}}}, "'adapt.early_stop.min_fall'");
  expect_error({{"inpainting", true}, {"refine", false}}, "'adapt.inpainting' needs 'refine'");
  expect_error({{"max_bad_steps", 0}}, "'adapt.max_bad_steps' must be 1..1000");
}

TEST(AdaptTrainConfig, IsOneStageOfTheRecipe) {
  AdaptConfig a;
  a.steps = 30;
  a.lr = 3e-4f;
  const net::ModelConfig m = net::ModelConfig::preset_named("lite");
  ModelTraining stage1;
  stage1.refine = false;
  const TrainConfig t = adapt_train_config(a, m, stage1, {320, 192, true});
  t.validate();
  ASSERT_EQ(t.stages.size(), 1u);
  EXPECT_EQ(t.stages[0].steps, 30);
  EXPECT_FLOAT_EQ(t.stages[0].lr, 3e-4f);
  EXPECT_FALSE(t.stages[0].refine);  // the model's own: a stage-1 model stays stage 1
  EXPECT_EQ(t.crop_w, 320);
  EXPECT_EQ(t.crop_h, 192);
  EXPECT_TRUE(adapt_train_config(a, m, ModelTraining{}, {64, 64, true}).stages[0].refine);
  a.refine = false;
  EXPECT_FALSE(adapt_train_config(a, m, ModelTraining{}, {64, 64, true}).stages[0].refine);
}

TEST(AdaptTrainConfig, TakesTheModelsLossWeightsUnlessTheRecipeSetsThem) {
  const net::ModelConfig m = net::ModelConfig::preset_named("lite");
  ModelTraining trained;
  trained.lambdas.photo = 0.1f;
  trained.lambdas.census = 0.02f;
  AdaptConfig a;
  const Lambdas got = adapt_train_config(a, m, trained, {64, 64, true}).stages[0].lambdas;
  EXPECT_FLOAT_EQ(got.photo, 0.1f);
  EXPECT_FLOAT_EQ(got.census, 0.02f);
  EXPECT_FLOAT_EQ(got.smooth, Lambdas{}.smooth);
  a.lambdas = Lambdas{};
  a.lambdas->smooth = 0.5f;
  const Lambdas set = adapt_train_config(a, m, trained, {64, 64, true}).stages[0].lambdas;
  EXPECT_FLOAT_EQ(set.photo, Lambdas{}.photo);
  EXPECT_FLOAT_EQ(set.census, Lambdas{}.census);
  EXPECT_FLOAT_EQ(set.smooth, 0.5f);
}

}  // namespace
}  // namespace occ::train

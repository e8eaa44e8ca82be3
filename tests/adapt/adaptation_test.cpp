// Test-time adaptation (train/adapter.h) on a real crop of the shared samples, with the
// shipped model: the test that fails when adaptation breaks. A short adaptation must lower
// the pair's EPE by a stated factor, must change nothing at learning rate 0, and must give
// the same flow bit for bit when run again.
#include <gtest/gtest.h>

#include <optional>
#include <stdexcept>

#include "data/augment.h"
#include "data/dataset.h"
#include "data/metrics.h"
#include "engine/io/safetensors.h"
#include "net/inference.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"
#include "train/adapter.h"

namespace occ {
namespace {
namespace fs = std::filesystem;

// Frames only (no ground truth reaches the adaptation) and the crop's ground truth.
struct Crop {
  data::Sample frames;
  data::FlowField gt;
};

// The 320 x 256 centre of a shared pair: a real crop, adapted on as a whole (a step takes a
// fraction of a second at this size).
Crop real_crop(const char* kind, const char* folder) {
  const auto ds = data::open_dataset(kind, testing::shared_data_dir() / folder);
  const data::Sample s = ds->get(0);
  const int w = 320, h = 256, x = (s.img1.w - w) / 2, y = (s.img1.h - h) / 2;
  Crop c;
  c.frames.name = std::string(kind) + "-crop";
  c.frames.img1 = data::crop_image(s.img1, x, y, w, h);
  c.frames.img2 = data::crop_image(s.img2, x, y, w, h);
  c.gt = data::FlowField(w, h);
  for (int yy = 0; yy < h; ++yy)
    for (int xx = 0; xx < w; ++xx) {
      const size_t i = size_t(yy) * w + xx, j = size_t(y + yy) * s.img1.w + (x + xx);
      c.gt.u()[i] = s.flow->u()[j];
      c.gt.v()[i] = s.flow->v()[j];
      c.gt.valid[i] = s.flow->valid[j];
    }
  return c;
}

struct Outcome {
  std::vector<float> flow;
  double epe = 0;
  train::AdaptResult result;
};

Outcome predict(const Crop& c, const Graph* weights) {
  net::FlowPredictor pred(testing::context(), testing::shipped_model());
  if (weights) pred.use_weights_of(*weights);
  const auto& a = c.frames.img1;
  const auto& b = c.frames.img2;
  net::FlowPrediction p = pred.predict({a.w, a.h, a.data.data()}, {b.w, b.h, b.data.data()});
  Outcome o;
  data::FlowField f(p.w, p.h);
  f.data = p.flow;
  o.flow = p.flow;
  o.epe = data::evaluate_flow(f, c.gt).epe;
  return o;
}

Outcome adapt(const Crop& c, int steps, float lr) {
  train::AdaptConfig cfg;
  cfg.steps = steps;
  cfg.lr = lr;
  cfg.early_stop.enabled = false;
  train::Adapter ad(testing::context(), read_safetensors(testing::shipped_model()),
                    testing::shipped_model(), data::frames_only(c.frames), cfg);
  EXPECT_TRUE(ad.crop().whole);
  const train::AdaptResult r = ad.run();
  EXPECT_EQ(r.steps, steps);
  Outcome o = predict(c, &ad.graph());
  o.result = r;
  return o;
}

constexpr int kSteps = 40;
// On Dimetrodon's crop the EPE after kSteps at the default learning rate is at most this
// share of the model's (measured on the shipped model, with its own loss weights: 0.401 ->
// 0.213 px, a factor of 0.53).
constexpr double kFactor = 0.75;

TEST(Adaptation, LowersTheEpeOfARealPairAndNothingAtLearningRateZero) {
  OCCFLOW_REQUIRE_DATA("middlebury");
  const Crop c = real_crop("middlebury", "middlebury");
  const Outcome base = predict(c, nullptr);
  const Outcome adapted = adapt(c, kSteps, train::AdaptConfig{}.lr);
  std::printf("Dimetrodon crop 320x256: EPE %.3f -> %.3f after %d steps (loss %.4f -> %.4f)\n",
              base.epe, adapted.epe, kSteps, adapted.result.first_loss, adapted.result.last_loss);
  EXPECT_LT(adapted.epe, kFactor * base.epe);
  EXPECT_LT(adapted.result.last_loss, adapted.result.first_loss);
  // Learning rate 0: every Adam update is 0, so the flow is the model's, bit for bit.
  const Outcome frozen = adapt(c, 5, 0.0f);
  EXPECT_EQ(frozen.flow, base.flow);
  EXPECT_DOUBLE_EQ(frozen.epe, base.epe);
}

TEST(Adaptation, IsDeterministic) {
  OCCFLOW_REQUIRE_DATA("middlebury");
  const Crop c = real_crop("middlebury", "middlebury");
  const Outcome a = adapt(c, 6, 2e-4f), b = adapt(c, 6, 2e-4f);
  EXPECT_EQ(a.flow, b.flow);
  EXPECT_NE(a.flow, predict(c, nullptr).flow);  // and it did something
}

// The loss weights: the model file's own ("lambdas", what its last stage trained with),
// SPEC's where it has none, the recipe's where it sets them; unreadable ones are refused
// naming the file. (Built, not run: the step graph is only made by run().)
TEST(Adaptation, GoesOnWithTheModelsOwnLossWeights) {
  OCCFLOW_REQUIRE_DATA("middlebury");
  const Crop c = real_crop("middlebury", "middlebury");
  auto lambdas_of = [&](const std::optional<std::string>& meta, const train::AdaptConfig& cfg) {
    StFile m = read_safetensors(testing::shipped_model());
    m.metadata.erase("lambdas");
    if (meta) m.metadata["lambdas"] = *meta;
    train::Adapter ad(testing::context(), std::move(m), "model.safetensors",
                      data::frames_only(c.frames), cfg);
    return ad.lambdas();
  };
  const train::AdaptConfig plain;
  const loss::Lambdas own = lambdas_of(R"({"photo": 0.25, "census": 0.03, "smooth": 0.07})", plain);
  EXPECT_FLOAT_EQ(own.photo, 0.25f);
  EXPECT_FLOAT_EQ(own.census, 0.03f);
  EXPECT_FLOAT_EQ(own.smooth, 0.07f);
  EXPECT_FLOAT_EQ(own.inpaint, loss::Lambdas{}.inpaint);
  const loss::Lambdas spec = lambdas_of(std::nullopt, plain);
  EXPECT_FLOAT_EQ(spec.photo, 1.0f);
  EXPECT_FLOAT_EQ(spec.census, 0.01f);
  train::AdaptConfig set;
  set.lambdas = loss::Lambdas{};
  set.lambdas->census = 0.5f;
  const loss::Lambdas given = lambdas_of(R"({"photo": 0.25})", set);
  EXPECT_FLOAT_EQ(given.photo, 1.0f);
  EXPECT_FLOAT_EQ(given.census, 0.5f);
  for (const char* bad : {"{\"photo\": ", R"({"colour": 1})", R"({"photo": "0.1"})"}) {
    try {
      lambdas_of(std::string(bad), plain);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("model.safetensors: metadata \"lambdas\""),
                std::string::npos)
          << e.what();
    }
  }
  // The shipped model carries the weights of its last stage (configs/default-model-frames.json).
  const loss::Lambdas shipped = [&] {
    train::Adapter ad(testing::context(), read_safetensors(testing::shipped_model()),
                      testing::shipped_model(), data::frames_only(c.frames), plain);
    return ad.lambdas();
  }();
  EXPECT_FLOAT_EQ(shipped.photo, 0.1f);
  EXPECT_FLOAT_EQ(shipped.census, 0.02f);
}

}  // namespace
}  // namespace occ

// The 8 ablation switch combinations (SPEC §6) through one training step each: every
// combination builds, runs and gives finite terms whose weighted sum is the total; the
// inpainting term exists exactly when switched on; bdw and exclude_occlusion change the
// losses but never the network's output.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "engine/runtime/context.h"
#include "reference/ref_tensor.h"
#include "train/step_graph.h"

namespace occ::train {
namespace {

TrainConfig tiny() {
  TrainConfig c = TrainConfig::demo("/tmp/occflow-switches");
  nlohmann::json m = {{"preset", "custom"},
                      {"pyramid_channels", {4, 4, 4, 4, 4, 4}},
                      {"nc", 4},
                      {"estimator_widths", {4, 4, 4, 4, 4}},
                      {"context_widths", {4, 4, 4, 4, 4, 4}},
                      {"appflow_encoder", {4, 4}},
                      {"appflow_estimator", {4, 4, 4, 4, 4}},
                      {"appflow_context", {4, 4, 4, 4, 4, 4}},
                      {"final_refine", false},
                      // Unnormalised features keep this random network's flows near zero,
                      // which the BDW-against-plain-warp comparison below relies on.
                      {"corr_normalize", "none"}};
  c.model = net::ModelConfig::from_json(m);
  c.crop_h = c.crop_w = 64;
  c.batch = 1;
  return c;
}

TEST(Switches, AllEightCombinationsRun) {
  ContextOptions o;
  o.quiet = true;
  Context ctx(o);
  TrainConfig cfg = tiny();
  const int rh = 80, rw = 80;
  data::TrainBatch b;
  b.n = 1;
  b.h = b.w = 64;
  b.rh = rh;
  b.rw = rw;
  ref::Rng rng(11);
  auto fill = [&](std::vector<float>& v, size_t n) {
    v.resize(n);
    for (auto& x : v) x = float(rng.uniform(0, 1));
  };
  fill(b.raw1, 3 * rh * rw);
  fill(b.raw2, 3 * rh * rw);
  // The crops are the raw windows at p0 = (8, 8); the network input is a jittered copy.
  b.p0 = {8, 8};
  b.crop1.resize(3 * 64 * 64);
  b.crop2.resize(3 * 64 * 64);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        b.crop1[(c * 64 + y) * 64 + x] = b.raw1[(c * rh + y + 8) * rw + x + 8];
        b.crop2[(c * 64 + y) * 64 + x] = b.raw2[(c * rh + y + 8) * rw + x + 8];
      }
  b.img1 = b.crop1;
  b.img2 = b.crop2;
  for (auto& v : b.img1) v = 0.9f * v + 0.05f;

  std::vector<float> flow_plain, flow_refined;
  float photo_bdw_on = -1, photo_bdw_off = -1;
  for (int m = 0; m < 8; ++m) {
    bool bdw = m & 1, excl = m & 2, inp = m & 4;
    StageConfig st{"s", 1, 0.0f, inp, bdw, excl, inp, {}};
    StepGraph sg(ctx, cfg, st, rh, rw);
    sg.model().initialize(sg.graph(), 5);
    sg.upload(b);
    StepResult r = sg.run(0.0f);
    std::string what = "bdw " + std::to_string(bdw) + " excl " + std::to_string(excl) + " inp " +
                       std::to_string(inp);
    ASSERT_TRUE(r.finite) << what;
    for (float v : {r.photo, r.census, r.smooth, r.total}) EXPECT_TRUE(std::isfinite(v)) << what;
    EXPECT_GT(r.photo, 0.0f) << what;
    float want = r.photo + 0.01f * r.census + 0.05f * r.smooth + (inp ? r.inpaint : 0.0f);
    EXPECT_NEAR(r.total, want, 1e-5f * std::abs(want)) << what;
    if (inp) {
      EXPECT_GT(r.inpaint, 0.0f) << what;
    }
    auto flow = sg.read("flow");
    auto& ref = inp ? flow_refined : flow_plain;
    if (ref.empty())
      ref = flow;
    else  // the loss switches never change the network's output
      EXPECT_EQ(std::memcmp(ref.data(), flow.data(), 4 * flow.size()), 0) << what;
    if (!excl && !inp) (bdw ? photo_bdw_on : photo_bdw_off) = r.photo;
  }
  // With the same (near-zero) flow, BDW samples the same pixels as the plain warp inside
  // the crop; it differs only where the sample falls outside the crop, so the two agree
  // closely but not exactly.
  EXPECT_NE(photo_bdw_on, photo_bdw_off);
  EXPECT_NEAR(photo_bdw_on, photo_bdw_off, 0.05f * photo_bdw_off);
  EXPECT_NE(std::memcmp(flow_plain.data(), flow_refined.data(), 4 * flow_plain.size()), 0);
}

}  // namespace
}  // namespace occ::train

// Learning does not break: a short unsupervised run (SPEC's losses, stage-1 switches) of a
// narrow model on synthetic pairs of a translated textured background must bring the
// held-out EPE below 0.8 x the zero-flow EPE. Every other test checks values and gradients
// op by op; this one fails when they are all right and the network still does not learn:
// it ends at 0.67 x; with corr_normalize `none` at 0.98 x, with the correlation's
// gradient to the features cut at 0.97 x (at 200 steps; docs/TRAINING.md, "The learning
// test").
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"

namespace {

namespace fs = std::filesystem;

// The run: 64 x 64 crops of batch 4, one unsupervised stage, cosine decay; the model is
// `lite`'s shape at widths of 8 / 16 (3 steps a second on lavapipe, 2 cores).
constexpr int kBatch = 4, kSteps = 160;
constexpr float kLr = 1e-3f;

nlohmann::json narrow_model() {
  return {{"preset", "custom"},
          {"pyramid_channels", {8, 16, 16, 16, 16, 16}},
          {"nc", 8},
          {"estimator_widths", {16, 16, 16, 16, 16}},
          {"context_widths", {16, 16, 16, 16, 16, 16}},
          {"appflow_encoder", {8, 8}},
          {"appflow_estimator", {8, 8, 8, 8, 8}},
          {"appflow_context", {8, 8, 8, 8, 8, 8}},
          {"final_refine", false},
          {"corr_normalize", "moments"}};
}

int sh(const std::string& cmd, const fs::path& log) {
  const int rc = std::system((cmd + " > " + log.string() + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}

TEST(Learning, ShortRunBeatsZeroFlow) {
  const std::string bin = occ::testing::occflow_binary();
  const fs::path d = occ::testing::temp_dir("learning");
  const fs::path log = d / "out.txt";
  const std::string kScene = " --detail 4 --shapes 0 --bg-rotation 0 --bg-zoom 0 --val-fraction 0";
  // A background translated by up to 4 px a pair (no shapes, rotation or zoom), fine
  // textures; training frames a little larger than the crop (BDW's raw window), held-out
  // pairs at the crop's size from another seed.
  ASSERT_EQ(sh(bin + " synth --out " + (d / "train").string() +
                   " --count 200 --size 80x80 --seed 11" + kScene,
               log),
            0)
      << slurp(log);
  ASSERT_EQ(sh(bin + " synth --out " + (d / "val").string() +
                   " --count 12 --size 64x64 --seed 1000003" + kScene,
               log),
            0)
      << slurp(log);
  const fs::path cfg = d / "config.json";
  {
    std::ofstream f(cfg);
    f << nlohmann::json{
        {"model", narrow_model()},
        {"augment",
         {{"hflip", false},
          {"vflip", false},
          {"swap", false},
          {"brightness", 0},
          {"contrast", 0},
          {"saturation", 0},
          {"hue", 0},
          {"gamma", 0}}},
        {"crop", {64, 64}},
        {"batch", kBatch},
        {"seed", 1},
        {"train", {{{"kind", "synth"}, {"root", (d / "train").string()}, {"split", "train"}}}},
        {"val", {{"kind", "synth"}, {"root", (d / "val").string()}, {"split", "train"}}},
        {"stages",
         {{{"name", "stage1"},
           {"steps", kSteps},
           {"lr", kLr},
           {"lr_schedule", "cosine"},
           {"refine", false}}}},
        {"val_interval", kSteps},
        {"checkpoint_interval", 0},
        {"log_interval", 10},
        {"out_dir", (d / "run").string()}};
  }
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(sh(bin + " train --quiet --config " + cfg.string(), log), 0) << slurp(log);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double epe = -1, zero = -1;
  std::ifstream lf(d / "run" / "log.jsonl");
  for (std::string line; std::getline(lf, line);) {
    nlohmann::json j = nlohmann::json::parse(line);
    if (j.value("type", "") == "val") {
      epe = j["epe"];
      zero = j["zero_epe"];
    }
  }
  ASSERT_GT(zero, 0) << "no validation record in " << (d / "run" / "log.jsonl");
  std::printf(
      "[learning] held-out EPE %.3f px vs zero flow %.3f px (%.0f%%) after %d steps, %.0f s\n", epe,
      zero, 100 * epe / zero, kSteps, secs);
  EXPECT_LT(epe, 0.8 * zero)
      << "the network no longer learns (docs/TRAINING.md, 'The learning test')";
}

}  // namespace

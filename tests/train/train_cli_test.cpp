// occflow train end to end on a tiny model: a bad config field is a clear error, stage
// switching keeps weights and Adam moments, --resume is bit-identical, SIGTERM leaves a
// loadable checkpoint, and the log / plots are written.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "engine/io/safetensors.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"
#include "tests/common/tiny_model.h"

namespace {

namespace fs = std::filesystem;

std::string binary() {
  return occ::testing::occflow_binary();
}

int sh(const std::string& cmd, std::string* out = nullptr) {
  std::string full = cmd + " > /tmp/occflow-train-test.out 2>&1";
  int rc = std::system(full.c_str());
  if (out) {
    std::ifstream f("/tmp/occflow-train-test.out");
    *out = std::string((std::istreambuf_iterator<char>(f)), {});
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A tiny model and schedule so each step takes a fraction of a second on lavapipe.
std::string tiny_config(const fs::path& dir, const std::string& stages) {
  fs::path cfg = dir / "config.json";
  std::ofstream f(cfg);
  f << R"({"model": )" << occ::testing::kTinyModelJson << R"(,
       "crop": [64, 64], "batch": 1, "seed": 7, "loader_threads": 1,
       "train": [{"kind": "synth", "root": ")"
    << (dir / "synth").string() << R"(", "split": "train"}],
       "val": {"kind": "synth", "root": ")"
    << (dir / "synth").string() << R"(", "split": "train", "max_pairs": 2},
       "val_interval": 0, "checkpoint_interval": 2, "log_interval": 1,
       "out_dir": ")"
    << (dir / "run").string() << R"(", "stages": )" << stages << "}";
  return cfg.string();
}

fs::path make_data() {
  static fs::path dir = [] {
    fs::path d = occ::testing::temp_dir("train");
    EXPECT_EQ(sh(binary() + " synth --out " + (d / "synth").string() +
                 " --count 6 --size 80x80 --seed 3"),
              0);
    return d;
  }();
  return dir;
}

std::vector<float> param(const fs::path& ckpt, const std::string& name) {
  auto f = occ::read_safetensors(ckpt);
  auto* t = f.find(name);
  return t ? t->data : std::vector<float>{};
}

TEST(TrainCli, BadConfigFieldIsNamed) {
  fs::path d = make_data();
  std::string out;
  EXPECT_NE(
      sh(binary() + " train --config " + tiny_config(d, "[]") + " --set stages=[] --print-config",
         &out),
      0);
  EXPECT_NE(out.find("stages"), std::string::npos) << out;
  EXPECT_NE(sh(binary() + " train --set bogus_field=1 --print-config", &out), 0);
  EXPECT_NE(out.find("bogus_field"), std::string::npos) << out;
  EXPECT_NE(sh(binary() + " train --set batch=\\\"four\\\" --print-config", &out), 0);
  EXPECT_NE(out.find("batch"), std::string::npos) << out;
  EXPECT_NE(sh(binary() + " train --config /nonexistent/c.json", &out), 0);
  EXPECT_NE(out.find("/nonexistent/c.json"), std::string::npos) << out;
}

TEST(TrainCli, ResumeIsBitIdenticalAndStagesCarryState) {
  fs::path d = make_data();
  const std::string stages =
      R"([{"name": "stage1", "steps": 4, "lr": 1e-3},
          {"name": "stage2", "steps": 2, "lr": 0, "exclude_occlusion": true}])";
  std::string cfg = tiny_config(d, stages);
  fs::remove_all(d / "run");
  std::string out;
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg, &out), 0) << out;
  fs::path ck = d / "run" / "checkpoints";
  auto straight = param(ck / "last.safetensors", "context.3.weight");
  auto after4 = param(ck / "step-00000004.safetensors", "context.3.weight");
  auto m4 = param(ck / "step-00000004.safetensors", "adam.m.context.3.weight");
  auto m6 = param(ck / "step-00000006.safetensors", "adam.m.context.3.weight");
  ASSERT_FALSE(straight.empty());
  // Stage 2 runs with lr 0: weights and moments are exactly those stage 1 left.
  EXPECT_EQ(after4, straight);
  EXPECT_EQ(m4, m6);
  double mabs = 0;
  for (float v : m4) mabs += std::abs(v);
  EXPECT_GT(mabs, 0.0);
  EXPECT_TRUE(fs::exists(d / "run" / "log.jsonl"));
  EXPECT_TRUE(fs::exists(d / "run" / "plot_loss.png"));

  // 2 steps, stop, resume: the same bytes as 4 straight steps.
  fs::remove_all(d / "run");
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --stop-after 2", &out), 0) << out;
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --resume", &out), 0) << out;
  EXPECT_EQ(param(ck / "step-00000004.safetensors", "context.3.weight"), after4);
  EXPECT_EQ(param(ck / "last.safetensors", "adam.v.pyramid.0.0.weight"),
            param(ck / "step-00000006.safetensors", "adam.v.pyramid.0.0.weight"));
}

// config.init_weights starts a run from another run's weights (fine-tuning), with Adam's
// moments at zero; a model of another configuration or a missing file is refused by name.
TEST(TrainCli, InitWeightsStartsFromAnotherRunsWeights) {
  fs::path d = make_data();
  std::string out;
  std::string cfg = tiny_config(d, R"([{"name": "stage1", "steps": 2, "lr": 1e-3}])");
  fs::remove_all(d / "run");
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg, &out), 0) << out;
  const fs::path base = d / "base.safetensors";
  fs::copy_file(d / "run" / "checkpoints" / "last.safetensors", base,
                fs::copy_options::overwrite_existing);
  ASSERT_EQ(
      sh(binary() + " export " + base.string() + " -o " + (d / "base-model.safetensors").string()),
      0);
  const auto base_w = param(base, "context.3.weight");
  ASSERT_FALSE(base_w.empty());

  // lr 0: the weights are the base's exactly. lr 1e-3: Adam's first step from zero
  // moments moves each weight by lr (m / sqrt(v) = sign(g)); the base's moments would not.
  // (tiny_config writes one config.json: each run writes its own just before it.)
  const std::string stages0 = R"([{"name": "tune", "steps": 2, "lr": 0}])";
  const std::string stages1 = R"([{"name": "tune", "steps": 1, "lr": 1e-3}])";
  const fs::path last = d / "run" / "checkpoints" / "last.safetensors";
  for (const fs::path& from : {base, d / "base-model.safetensors"}) {
    const std::string init = " --set init_weights=\\\"" + from.string() + "\\\"";
    fs::remove_all(d / "run");
    ASSERT_EQ(sh(binary() + " train --quiet --config " + tiny_config(d, stages0) + init, &out), 0)
        << out;
    EXPECT_EQ(param(last, "context.3.weight"), base_w) << from;
    fs::remove_all(d / "run");
    ASSERT_EQ(sh(binary() + " train --quiet --config " + tiny_config(d, stages1) + init, &out), 0)
        << out;
    const auto w = param(last, "context.3.weight");
    ASSERT_EQ(w.size(), base_w.size());
    size_t by_lr = 0;
    for (size_t i = 0; i < w.size(); ++i) {
      const double step = std::abs(double(w[i]) - double(base_w[i]));
      by_lr += step > 0.9e-3 && step < 1.01e-3;
    }
    EXPECT_GT(by_lr, w.size() * 9 / 10) << from << ": " << by_lr << " of " << w.size();
  }
  // Against the initialisation the same run starts elsewhere.
  const std::string cfg0 = tiny_config(d, stages0);
  fs::remove_all(d / "run");
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg0, &out), 0) << out;
  EXPECT_NE(param(d / "run" / "checkpoints" / "last.safetensors", "context.3.weight"), base_w);

  fs::remove_all(d / "run");
  EXPECT_NE(sh(binary() + " train --quiet --config " + cfg0 + " --set init_weights=\\\"" +
                   base.string() + "\\\" --set model.nc=2",
               &out),
            0);
  EXPECT_NE(out.find("different model configuration"), std::string::npos) << out;
  EXPECT_NE(out.find(base.string()), std::string::npos) << out;
  EXPECT_NE(sh(binary() + " train --quiet --config " + cfg0 +
                   " --set init_weights=\\\"/nonexistent/w.safetensors\\\"",
               &out),
            0);
  EXPECT_NE(out.find("/nonexistent/w.safetensors"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "run" / "checkpoints" / "last.safetensors"));
}

// A checkpoint records its stage's loss weights ("lambdas"), which test-time adaptation
// goes on with; export keeps them, and derives them from train_config for a checkpoint
// written before they were recorded.
TEST(TrainCli, CheckpointsAndExportsCarryTheStagesLossWeights) {
  fs::path d = make_data();
  const std::string stages =
      R"([{"name": "a", "steps": 2, "lr": 1e-3},
          {"name": "b", "steps": 2, "lr": 1e-3, "lambdas": {"photo": 0.1, "census": 0.02}}])";
  fs::remove_all(d / "run");
  std::string out;
  ASSERT_EQ(sh(binary() + " train --quiet --config " + tiny_config(d, stages), &out), 0) << out;
  const fs::path ck = d / "run" / "checkpoints";
  auto lambdas = [](const fs::path& f) {
    const occ::StFile m = occ::read_safetensors(f.string());
    auto it = m.metadata.find("lambdas");
    return it == m.metadata.end() ? nlohmann::json() : nlohmann::json::parse(it->second);
  };
  const nlohmann::json spec = {
      {"photo", 1.0}, {"census", 0.01}, {"inpaint", 1.0}, {"smooth", 0.05}};
  const nlohmann::json tuned = {
      {"photo", 0.1}, {"census", 0.02}, {"inpaint", 1.0}, {"smooth", 0.05}};
  auto near = [](const nlohmann::json& a, const nlohmann::json& b) {
    if (!a.is_object() || a.size() != b.size()) return false;
    for (const auto& [k, v] : b.items())
      if (!a.contains(k) || std::abs(a[k].get<double>() - v.get<double>()) > 1e-7) return false;
    return true;
  };
  EXPECT_TRUE(near(lambdas(ck / "step-00000002.safetensors"), spec))
      << lambdas(ck / "step-00000002.safetensors");
  EXPECT_TRUE(near(lambdas(ck / "last.safetensors"), tuned)) << lambdas(ck / "last.safetensors");
  const fs::path model = d / "tuned-model.safetensors";
  ASSERT_EQ(sh(binary() + " export " + (ck / "last.safetensors").string() + " -o " + model.string(),
               &out),
            0)
      << out;
  EXPECT_TRUE(near(lambdas(model), tuned)) << lambdas(model);
  // An older checkpoint: no "lambdas", only train_config and stage_index.
  occ::StFile old = occ::read_safetensors((ck / "last.safetensors").string());
  old.metadata.erase("lambdas");
  const fs::path old_ck = d / "old-checkpoint.safetensors";
  occ::write_safetensors(old_ck.string(), old);
  ASSERT_EQ(sh(binary() + " export " + old_ck.string() + " -o " + model.string(), &out), 0) << out;
  EXPECT_TRUE(near(lambdas(model), tuned)) << lambdas(model);
}

// scripts/ablation.sh trains each stage as its own run (--steps S1,0 then S1,S2 --resume)
// and copies a row to its siblings at the boundary: that must be the straight run.
TEST(TrainCli, AStageRunResumedUnderLongerStagesIsTheStraightRun) {
  fs::path d = make_data();
  const std::string stages =
      R"([{"name": "stage1", "steps": 3, "lr": 1e-3, "lr_schedule": "cosine"},
          {"name": "stage2", "steps": 2, "lr": 5e-4, "exclude_occlusion": true}])";
  std::string cfg = tiny_config(d, stages) + " --quiet --set val_interval=2";
  fs::path ck = d / "run" / "checkpoints";
  fs::remove_all(d / "run");
  std::string out;
  ASSERT_EQ(sh(binary() + " train --config " + cfg, &out), 0) << out;
  const auto straight = param(ck / "last.safetensors", "context.3.weight");
  const auto straight_v = param(ck / "last.safetensors", "adam.v.context.3.weight");
  fs::remove_all(d / "run");
  ASSERT_EQ(sh(binary() + " train --config " + cfg + " --steps 3,0", &out), 0) << out;
  ASSERT_EQ(sh(binary() + " train --config " + cfg + " --steps 3,2 --resume", &out), 0) << out;
  ASSERT_FALSE(straight.empty());
  EXPECT_EQ(param(ck / "last.safetensors", "context.3.weight"), straight);
  EXPECT_EQ(param(ck / "last.safetensors", "adam.v.context.3.weight"), straight_v);
  // The validation records of a synth set split the occluded pixels by the frame.
  std::ifstream log(d / "run" / "log.jsonl");
  int vals = 0;
  for (std::string line; std::getline(log, line);) {
    auto j = nlohmann::json::parse(line);
    if (j["type"] != "val") continue;
    ++vals;
    for (const char* k : {"epe", "epe_noc", "epe_occ", "epe_oof", "epe_occ_in"})
      EXPECT_TRUE(j.contains(k) && (j[k].is_number() || j[k].is_null())) << k << ": " << line;
    EXPECT_TRUE(j["epe_oof"].is_number()) << line;
  }
  EXPECT_GE(vals, 2);
}

TEST(TrainCli, AStageOnItsOwnSetsTrainsOnThemAndResumesAsTheStraightRun) {
  fs::path d = make_data();
  const fs::path other = d / "synth-other";
  if (!fs::exists(other / "synth.json")) {
    ASSERT_EQ(sh(binary() + " synth --out " + other.string() + " --count 4 --size 80x80 --seed 11"),
              0);
  }
  const std::string own = R"(, "train": [{"kind": "synth", "root": ")" + other.string() + R"("}])";
  auto stages = [&](const std::string& stage2_extra) {
    return R"([{"name": "stage1", "steps": 3, "lr": 1e-3},
               {"name": "stage2", "steps": 3, "lr": 1e-3)" +
           stage2_extra + "}]";
  };
  fs::path ck = d / "run" / "checkpoints";
  std::string out;
  fs::remove_all(d / "run");
  ASSERT_EQ(sh(binary() + " train --quiet --config " + tiny_config(d, stages("")), &out), 0) << out;
  const auto same_sets = param(ck / "last.safetensors", "context.3.weight");
  fs::remove_all(d / "run");
  const std::string cfg = tiny_config(d, stages(own));
  ASSERT_EQ(sh(binary() + " train --config " + cfg, &out), 0) << out;
  EXPECT_NE(out.find("stage stage2 trains on synth-train (4 pairs)"), std::string::npos) << out;
  const auto straight = param(ck / "last.safetensors", "context.3.weight");
  ASSERT_FALSE(straight.empty());
  EXPECT_NE(straight, same_sets);  // stage 2 drew its batches from the other set
  // Resumed at the boundary, and in the middle of stage 2: the same weights.
  for (const char* first : {"3,0", "3,1"}) {
    fs::remove_all(d / "run");
    ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --steps " + first, &out), 0)
        << out;
    ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --steps 3,3 --resume", &out), 0)
        << out;
    EXPECT_EQ(param(ck / "last.safetensors", "context.3.weight"), straight) << first;
  }
  // The run's config keeps the stage's sets; a set without a root is refused by name.
  std::ifstream written(d / "run" / "config.json");
  const auto j = nlohmann::json::parse(written);
  EXPECT_EQ(j["stages"][1]["train"][0]["root"], other.string());
  EXPECT_FALSE(j["stages"][0].contains("train"));
  EXPECT_NE(sh(binary() + " train --print-config --config " +
                   tiny_config(d, stages(R"(, "train": [{"kind": "synth"}])")),
               &out),
            0);
  EXPECT_NE(out.find("stages[1].train[0]"), std::string::npos) << out;
}

TEST(TrainCli, StepDumpRoundTrip) {
  // SPEC §8: inputs, outputs, masks, the five loss terms and every parameter's gradient,
  // with the configuration and switches in the metadata, plus the checkpoint it used.
  fs::path d = make_data();
  std::string cfg = tiny_config(
      d,
      R"([{"name": "stage3", "steps": 1, "lr": 1e-5, "refine": true, "exclude_occlusion": true, "inpainting": true}])");
  fs::remove_all(d / "run");
  fs::path dump = d / "step.safetensors";
  std::string out;
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --dump-step " + dump.string(), &out),
            0)
      << out;
  auto f = occ::read_safetensors(dump);
  auto shape = [&](const std::string& n) {
    auto* t = f.find(n);
    return t ? t->shape : std::vector<int64_t>{-1};
  };
  using V = std::vector<int64_t>;
  EXPECT_EQ(shape("in.img1"), (V{1, 3, 64, 64}));
  EXPECT_EQ(shape("in.img2"), (V{1, 3, 64, 64}));
  EXPECT_EQ(shape("in.raw1").size(), 4u);
  EXPECT_EQ(shape("in.raw2").size(), 4u);
  EXPECT_EQ(shape("in.p0"), (V{1, 2}));
  EXPECT_EQ(shape("out.flow_f"), (V{1, 2, 64, 64}));
  EXPECT_EQ(shape("out.flow_b"), (V{1, 2, 64, 64}));
  EXPECT_EQ(shape("out.occ_f"), (V{1, 1, 64, 64}));
  EXPECT_EQ(shape("out.occ_b"), (V{1, 1, 64, 64}));
  for (const char* n : {"loss.photo", "loss.census", "loss.inpaint", "loss.smooth", "loss.total"})
    EXPECT_EQ(shape(n), (V{1})) << n;
  // Every parameter of the checkpoint has its gradient, with the same shape.
  fs::path ck = d / "step.checkpoint.safetensors";
  ASSERT_TRUE(fs::exists(ck));
  auto c = occ::read_safetensors(ck);
  int params = 0;
  for (const auto& t : c.tensors) {
    if (t.name.rfind("adam.", 0) == 0) continue;
    ++params;
    EXPECT_EQ(shape("grad." + t.name), t.shape) << t.name;
  }
  EXPECT_EQ(params, 2 * 49);  // 49 convolutions (SPEC §8 names), weight and bias each
  for (const char* k : {"config", "switches", "lambdas", "alpha1", "alpha2"})
    EXPECT_TRUE(f.metadata.count(k)) << k;
  EXPECT_NE(f.metadata.at("switches").find("\"inpainting\":true"), std::string::npos);
  // The total is the lambda-weighted sum of the terms (SPEC §5).
  float total = f.find("loss.photo")->data[0] + 0.01f * f.find("loss.census")->data[0] +
                f.find("loss.inpaint")->data[0] + 0.05f * f.find("loss.smooth")->data[0];
  EXPECT_NEAR(f.find("loss.total")->data[0], total, 1e-5 * std::abs(total));
}

TEST(TrainCli, SigtermLeavesALoadableCheckpoint) {
  fs::path d = make_data();
  std::string cfg = tiny_config(d, R"([{"name": "stage1", "steps": 100000, "lr": 1e-4}])");
  fs::remove_all(d / "run");
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int fd = ::open("/dev/null", 1);
    dup2(fd, 1);
    dup2(fd, 2);
    execl(binary().c_str(), binary().c_str(), "train", "--quiet", "--config", cfg.c_str(), nullptr);
    _exit(127);
  }
  // Wait until a few steps are logged, then ask it to stop.
  fs::path log = d / "run" / "log.jsonl";
  for (int i = 0; i < 600; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::ifstream f(log);
    std::string all((std::istreambuf_iterator<char>(f)), {});
    if (all.find("\"step\":3,") != std::string::npos) break;
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM);
  fs::path last = d / "run" / "checkpoints" / "last.safetensors";
  ASSERT_TRUE(fs::exists(last));
  auto f = occ::read_safetensors(last);
  EXPECT_NE(f.find("pyramid.0.0.weight"), nullptr);
  EXPECT_GE(std::stoi(f.metadata.at("step")), 3);
  // No temporary files left behind.
  for (auto& e : fs::directory_iterator(d / "run" / "checkpoints"))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace

// Data-parallel training end to end (docs/TRAINING.md, "Training on several devices"):
// `mpirun -np 2 --oversubscribe occflow train` on lavapipe with a tiny model. Two ranks give
// one process's gradients (to float32 rounding), the same rank count is bit-identical (two
// ranks as threads of one process, `--ranks 2`, too),
// --resume works across rank counts, and a killed rank, a rank without a device, a
// mismatched config and SIGTERM to mpirun each end every rank with a message.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "engine/io/safetensors.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"
#include "tests/common/tiny_model.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string binary() {
  return occ::testing::occflow_binary();
}

int sh(const std::string& cmd, std::string* out = nullptr) {
  const std::string file = "/tmp/occflow-dist-test.out";
  int rc = std::system((cmd + " > " + file + " 2>&1").c_str());
  if (out) {
    std::ifstream f(file);
    *out = std::string((std::istreambuf_iterator<char>(f)), {});
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// mpirun as root in a container, more ranks than cores allow, no core binding (ctest runs
// other tests beside). `kill_timeout`: Open MPI's odls_base_sigkill_timeout, the seconds
// mpirun waits before it forwards SIGTERM and again before SIGKILL (docs/TRAINING.md).
std::string mpirun_env(int kill_timeout = 1) {
  return "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
         "OMPI_MCA_odls_base_sigkill_timeout=" +
         std::to_string(kill_timeout);
}
// Open MPI's launcher: $OCCFLOW_MPIRUN (ctest sets the one CMake found), else mpirun.
std::string mpirun_path() {
  const char* e = std::getenv("OCCFLOW_MPIRUN");
  return e && *e ? e : "mpirun";
}
std::string mpirun_prefix(int kill_timeout = 1) {
  return mpirun_env(kill_timeout) + " " + mpirun_path() + " --oversubscribe --bind-to none ";
}
std::string mpirun(int np, int kill_timeout = 1) {
  return mpirun_prefix(kill_timeout) + "-np " + std::to_string(np) + " ";
}

fs::path data_dir() {
  static fs::path dir = [] {
    fs::path d = occ::testing::temp_dir("dist");
    EXPECT_EQ(sh(binary() + " synth --out " + (d / "synth").string() +
                 " --count 8 --size 80x80 --seed 3"),
              0);
    return d;
  }();
  return dir;
}

// A tiny model; global batch 2 (one sample a rank with two ranks). Stage 2 has the
// refinement, the inpainting loss and the occlusion exclusion, so every normalised term
// crosses the ranks.
// `lambdas`: both stages' lambdas (a JSON object), or none (SPEC's).
std::string config(const std::string& name, int steps1, int steps2,
                   const std::string& train_root = "", const std::string& lambdas = "") {
  fs::path d = data_dir();
  fs::path cfg = d / (name + ".json");
  std::ofstream f(cfg);
  f << R"({"model": )" << occ::testing::kTinyModelJson << R"(,
       "crop": [64, 64], "batch": 2, "seed": 7, "loader_threads": 1,
       "train": [{"kind": "synth", "root": ")"
    << (train_root.empty() ? (d / "synth").string() : train_root) << R"(", "split": "train"}],
       "val": {"kind": "synth", "root": ")"
    << (d / "synth").string() << R"(", "split": "train", "max_pairs": 2},
       "val_interval": 10, "checkpoint_interval": 5, "log_interval": 1,
       "out_dir": ")"
    << (d / name).string() << R"(", "stages": [
         {"name": "s1", "steps": )"
    << steps1 << R"(, "lr": 1e-4)" << (lambdas.empty() ? "" : ", \"lambdas\": " + lambdas) << R"(},
         {"name": "s2", "steps": )"
    << steps2 << R"(, "lr": 1e-4, "refine": true, "inpainting": true,
          "exclude_occlusion": true)"
    << (lambdas.empty() ? "" : ", \"lambdas\": " + lambdas) << "}]}";
  return cfg.string();
}

fs::path run_dir(const std::string& name) {
  return data_dir() / name;
}

std::map<std::string, std::vector<float>> tensors(const fs::path& ckpt) {
  std::map<std::string, std::vector<float>> out;
  for (const auto& t : occ::read_safetensors(ckpt).tensors) out[t.name] = t.data;
  return out;
}

// The worst relative difference (norm of the difference over the norm) over the tensors
// whose names end with `suffix` (every tensor: "").
double worst_relative(const fs::path& a, const fs::path& b, std::string* which,
                      const std::string& suffix = "") {
  auto ta = tensors(a), tb = tensors(b);
  EXPECT_EQ(ta.size(), tb.size());
  double worst = 0;
  for (const auto& [name, va] : ta) {
    if (name.rfind("adam.", 0) == 0 && !suffix.empty()) continue;
    if (name.size() < suffix.size() ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const auto& vb = tb[name];
    EXPECT_EQ(va.size(), vb.size()) << name;
    double d = 0, n = 0;
    for (size_t i = 0; i < va.size() && i < vb.size(); ++i) {
      d += (double(va[i]) - vb[i]) * (double(va[i]) - vb[i]);
      n += double(va[i]) * va[i];
    }
    const double r = std::sqrt(d) / std::max(std::sqrt(n), 1e-30);
    if (r > worst) {
      worst = r;
      *which = name;
    }
  }
  return worst;
}

bool same_tensors(const fs::path& a, const fs::path& b) {
  return tensors(a) == tensors(b);
}

std::vector<nlohmann::json> records(const fs::path& log, const std::string& type) {
  std::vector<nlohmann::json> out;
  std::ifstream f(log);
  for (std::string line; std::getline(f, line);) {
    auto j = nlohmann::json::parse(line);
    if (j["type"] == type) out.push_back(j);
  }
  return out;
}

// 20 steps on one process and on two ranks, each stopped after the first step and resumed:
// - the first step from the same initial weights agrees to float rounding (the Adam moments
//   after it hold the gradient);
// - a straight two-rank run gives the same weights as the stopped and resumed one;
// - one process continuing from the two ranks' step 1 takes their step 2 (the same batches:
//   a function of seed and step);
// - after 20 steps the runs have drifted apart only as far as float rounding takes Adam.
TEST(DistTrain, OneStepMatchesOneProcessThenTwentyStepsAndResumeAcrossRankCounts) {
  std::string out;
  const std::string cfg = config("run20", 20, 1);
  for (const char* d : {"run20-np1", "run20-np2", "run20-cut", "run20-cut-np1"})
    fs::remove_all(run_dir(d));
  auto train = [&](const std::string& launcher, const std::string& dir, const std::string& flags) {
    ASSERT_EQ(sh(launcher + binary() + " train --quiet --config " + cfg + " --out " +
                     run_dir(dir).string() + flags,
                 &out),
              0)
        << out;
  };
  const fs::path last = fs::path("checkpoints") / "last.safetensors";
  train("", "run20-np1", " --stop-after 1");
  train(mpirun(2), "run20-cut", " --stop-after 1");
  // Two ranks as threads of one process (`--ranks 2`) take the two processes' step, bit for bit.
  fs::remove_all(run_dir("run20-threads"));
  train("", "run20-threads", " --stop-after 1 --ranks 2");
  EXPECT_TRUE(same_tensors(run_dir("run20-cut") / last, run_dir("run20-threads") / last));
  {
    std::string which;
    const double w =
        worst_relative(run_dir("run20-np1") / last, run_dir("run20-cut") / last, &which);
    std::printf("first step, np 1 vs np 2: worst relative difference %.3g (%s)\n", w,
                which.c_str());
    EXPECT_LT(w, 1e-5) << which;
    auto a = records(run_dir("run20-np1") / "log.jsonl", "train");
    auto b = records(run_dir("run20-cut") / "log.jsonl", "train");
    ASSERT_EQ(a.size(), 1u);
    ASSERT_EQ(b.size(), 1u);
    for (const char* k : {"loss", "photo", "census", "smooth", "grad_norm", "out_of_frame"})
      EXPECT_NEAR(a[0][k].get<double>(), b[0][k].get<double>(),
                  1e-5 * std::abs(a[0][k].get<double>()))
          << k;
    EXPECT_TRUE(b[0].contains("comm_bytes"));
    EXPECT_GT(b[0]["comm_bytes"].get<double>(), 0);
  }
  fs::copy(run_dir("run20-cut"), run_dir("run20-cut-np1"), fs::copy_options::recursive);
  train("", "run20-np1", " --resume");
  train(mpirun(2), "run20-np2", "");
  train(mpirun(2), "run20-cut", " --resume");
  train("", "run20-cut-np1", " --resume");
  // Rank 0 alone writes: one log, the checkpoints, the plots.
  EXPECT_TRUE(fs::exists(run_dir("run20-np2") / "plot_loss.png"));
  EXPECT_TRUE(same_tensors(run_dir("run20-np2") / last, run_dir("run20-cut") / last));

  const fs::path step20 = fs::path("checkpoints") / "step-00000020.safetensors";
  const fs::path a20 = run_dir("run20-np1") / step20, b20 = run_dir("run20-np2") / step20;
  std::string which, which_bias;
  const double w = worst_relative(a20, b20, &which, ".weight");
  const double wb = worst_relative(a20, b20, &which_bias, ".bias");
  std::printf(
      "20 steps, np 1 vs np 2: worst relative difference of the conv weights %.3g (%s), of the "
      "biases %.3g (%s)\n",
      w, which.c_str(), wb, which_bias.c_str());
  // Adam turns the float rounding of a near-zero gradient into a step of the full learning
  // rate, so the runs drift apart (most in the biases, which start at 0 and stay small); the
  // first step above is the exact check.
  EXPECT_LT(w, 0.02) << which;
  auto a = records(run_dir("run20-np1") / "log.jsonl", "train");
  auto b = records(run_dir("run20-np2") / "log.jsonl", "train");
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_NEAR(a[i]["loss"].get<double>(), b[i]["loss"].get<double>(),
                0.05 * std::abs(a[i]["loss"].get<double>()))
        << "step " << a[i]["step"];
  // One process continues from the two ranks' step 1: its step 2 is theirs.
  auto n1 = records(run_dir("run20-cut-np1") / "log.jsonl", "train");
  ASSERT_EQ(n1.size(), b.size());
  EXPECT_EQ(n1[1]["step"], 2);
  EXPECT_NEAR(b[1]["loss"].get<double>(), n1[1]["loss"].get<double>(),
              1e-4 * std::abs(b[1]["loss"].get<double>()));
}

// lambdas.multiscale (not SPEC) adds a photometric and a census norm a coarse level; the
// ranks must add those too. One step of each stage on one process and on two ranks.
TEST(DistTrain, TheMultiscaleTermCrossesTheRanks) {
  std::string out;
  const std::string cfg = config("ms", 1, 1, "", R"({"smooth": 0.05, "multiscale": 0.5})");
  for (const char* d : {"ms-np1", "ms-np2"}) fs::remove_all(run_dir(d));
  ASSERT_EQ(sh(binary() + " train --quiet --config " + cfg + " --out " + run_dir("ms-np1").string(),
               &out),
            0)
      << out;
  ASSERT_EQ(sh(mpirun(2) + binary() + " train --quiet --config " + cfg + " --out " +
                   run_dir("ms-np2").string(),
               &out),
            0)
      << out;
  auto a = records(run_dir("ms-np1") / "log.jsonl", "train");
  auto b = records(run_dir("ms-np2") / "log.jsonl", "train");
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    ASSERT_TRUE(a[i].contains("multiscale")) << a[i].dump();
    EXPECT_GT(a[i]["multiscale"].get<double>(), 0);
    // Step 1 from the same weights agrees to float rounding; step 2 (the refinement's
    // stage) after one Adam update, which can turn that rounding into larger steps.
    const double tol = i == 0 ? 1e-5 : 1e-4;
    for (const char* k : {"loss", "photo", "census", "multiscale"})
      EXPECT_NEAR(a[i][k].get<double>(), b[i][k].get<double>(),
                  tol * std::abs(a[i][k].get<double>()))
          << "step " << i + 1 << " " << k;
  }
}

TEST(DistTrain, MismatchedConfigsAndAMissingDeviceStopAllRanks) {
  std::string out;
  const std::string cfg = config("refuse", 4, 0);
  const std::string one = "-np 1 " + binary() + " train --quiet --config " + cfg;
  auto t0 = Clock::now();
  EXPECT_NE(sh(mpirun_prefix() + one + " : " + one + " --seed 9", &out), 0);
  EXPECT_NE(out.find("rank 1: its training configuration differs from rank 0's in: seed"),
            std::string::npos)
      << out;
  EXPECT_NE(sh(mpirun_prefix() + one + " : " + one + " --device no-such-device", &out), 0);
  EXPECT_NE(out.find("rank 1: no Vulkan device matches 'no-such-device'"), std::string::npos)
      << out;
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 60);
  EXPECT_FALSE(fs::exists(run_dir("refuse") / "checkpoints" / "last.safetensors"));
}

// mpirun's pid -> the pid of the rank with OMPI_COMM_WORLD_RANK=rank (0: not yet there).
pid_t rank_pid(pid_t mpirun_pid, int rank) {
  std::string out;
  sh("pgrep -P " + std::to_string(mpirun_pid), &out);
  std::istringstream in(out);
  for (pid_t p; in >> p;) {
    std::ifstream env("/proc/" + std::to_string(p) + "/environ");
    std::string all((std::istreambuf_iterator<char>(env)), {});
    if (all.find("OMPI_COMM_WORLD_RANK=" + std::to_string(rank) + std::string(1, '\0')) !=
        std::string::npos)
      return p;
  }
  return 0;
}

// Starts a long two-rank run in the background; returns mpirun's pid once `steps` are logged.
pid_t start_long_run(const std::string& name, const fs::path& output, int steps) {
  const std::string cfg = config(name, 100000, 1);
  fs::remove_all(run_dir(name));
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    const std::string cmd = "export " + mpirun_env(3) + "; exec " + mpirun_path() +
                            " --oversubscribe --bind-to none -np 2 " + binary() +
                            " train --config " + cfg + " > " + output.string() + " 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), nullptr);
    _exit(127);
  }
  const fs::path log = run_dir(name) / "log.jsonl";
  const std::string want = "\"step\":" + std::to_string(steps) + ",";
  for (int i = 0; i < 900; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return -1;  // it ended early: a failure
    std::ifstream f(log);
    std::string all((std::istreambuf_iterator<char>(f)), {});
    if (all.find(want) != std::string::npos) break;
  }
  return pid;
}

void expect_clean_checkpoints(const fs::path& run, int min_step) {
  const fs::path last = run / "checkpoints" / "last.safetensors";
  ASSERT_TRUE(fs::exists(last));
  auto f = occ::read_safetensors(last);
  EXPECT_NE(f.find("pyramid.0.0.weight"), nullptr);
  EXPECT_GE(std::stoi(f.metadata.at("step")), min_step);
  for (auto& e : fs::directory_iterator(run / "checkpoints"))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

std::string read(const fs::path& p) {
  std::ifstream f(p);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}

TEST(DistTrain, AKilledRankStopsEveryRankWithinSeconds) {
  const fs::path output = data_dir() / "killed.out";
  pid_t pid = start_long_run("killed", output, 6);
  ASSERT_GT(pid, 0) << read(output);
  pid_t victim = rank_pid(pid, 1);
  ASSERT_GT(victim, 0) << read(output);
  auto t0 = Clock::now();
  kill(victim, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  const double took = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("a killed rank ended the run in %.1f s\n", took);
  EXPECT_LT(took, 30);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_NE(WEXITSTATUS(status), 0);
  const std::string out = read(output);
  EXPECT_NE(out.find("rank 1"), std::string::npos) << out;
  EXPECT_NE(out.find("signal 9"), std::string::npos) << out;
  expect_clean_checkpoints(run_dir("killed"), 5);
}

TEST(DistTrain, SigtermToMpirunWritesOneCheckpointAndStopsEveryRank) {
  const fs::path output = data_dir() / "sigterm.out";
  pid_t pid = start_long_run("sigterm", output, 6);
  ASSERT_GT(pid, 0) << read(output);
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  const std::string out = read(output);
  EXPECT_NE(out.find("stopped at step"), std::string::npos) << out;
  auto stops = records(run_dir("sigterm") / "log.jsonl", "stop");
  ASSERT_EQ(stops.size(), 1u) << out;
  EXPECT_EQ(stops[0]["signal"], SIGTERM);
  auto ckpts = records(run_dir("sigterm") / "log.jsonl", "checkpoint");
  ASSERT_FALSE(ckpts.empty());
  EXPECT_EQ(ckpts.back()["step"], stops[0]["step"]);
  expect_clean_checkpoints(run_dir("sigterm"), 6);
}

TEST(DistTrain, AnUnreadableSampleOnOneRankStopsAllAfterACheckpoint) {
  // One sample's first frame cut short: whichever rank draws it in the first epoch fails.
  const fs::path bad = data_dir() / "synth-bad";
  fs::remove_all(bad);
  fs::copy(data_dir() / "synth", bad, fs::copy_options::recursive);
  const fs::path victim = bad / "data" / "00005_img1.ppm";
  fs::resize_file(victim, 20);
  const std::string cfg = config("badsample", 20, 1, bad.string());
  fs::remove_all(run_dir("badsample"));
  std::string out;
  auto t0 = Clock::now();
  EXPECT_NE(sh(mpirun(2) + binary() + " train --quiet --config " + cfg, &out), 0);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 60);
  EXPECT_NE(out.find("rank "), std::string::npos) << out;
  EXPECT_NE(out.find("00005_img1.ppm"), std::string::npos) << out;
  EXPECT_NE(out.find("saved the checkpoint of step"), std::string::npos) << out;
  auto errors = records(run_dir("badsample") / "log.jsonl", "error");
  ASSERT_EQ(errors.size(), 1u) << out;
  expect_clean_checkpoints(run_dir("badsample"), 0);
}

}  // namespace

// The fault catalogue of docs/RELIABILITY.md: a tiny training run hit by SIGKILL, SIGTERM,
// a corrupt sample, a full or read-only output folder and a device error. For each, what is
// kept on disk, what the user is told and the exit code.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <regex>
#include <thread>

#include "base/rng.h"
#include "engine/io/safetensors.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"
#include "tests/reliability/fixtures.h"

extern char** environ;

namespace occ::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Proc {
  pid_t pid = -1;
  fs::path log;
};

// occflow with `args` in the background, stdout and stderr to `log`, after the shell
// commands `prefix` (limits, say).
Proc spawn(const std::string& args, const fs::path& log, const std::string& prefix = "") {
  const std::string cmd =
      fmt::format("{}exec {} {} > {} 2>&1", prefix, q(occflow_binary()), args, q(log));
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  Proc p{-1, log};
  if (posix_spawn(&p.pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0)
    throw std::runtime_error("posix_spawn failed");
  return p;
}

struct Ended {
  int exit = -1;    // exit code, or -1 when killed
  int signal = 0;   // the signal that killed it
  std::string out;  // its output
};

Ended wait_for(const Proc& p) {
  int st = 0;
  waitpid(p.pid, &st, 0);
  std::ifstream in(p.log);
  std::string out((std::istreambuf_iterator<char>(in)), {});
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, WIFSIGNALED(st) ? WTERMSIG(st) : 0, out};
}

fs::path write_config(const fs::path& dir, const std::string& name, const json& j) {
  const fs::path p = dir / name;
  std::ofstream(p) << j.dump(2);
  return p;
}

json config(const fs::path& out, int steps) {
  json j = tiny_train_config(out, reliability_synth());
  j["stages"][0]["steps"] = steps;
  return j;
}

int64_t step_of(const fs::path& ckpt) {
  return std::stoll(read_safetensors(ckpt).metadata.at("step"));
}

std::vector<fs::path> temporaries(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().find(".tmp") != std::string::npos) out.push_back(e.path());
  return out;
}

// The weights (no metadata) of a checkpoint, for bit-identical comparisons.
std::map<std::string, std::vector<float>> weights(const fs::path& ckpt) {
  std::map<std::string, std::vector<float>> w;
  for (auto& t : read_safetensors(ckpt).tensors) w[t.name] = t.data;
  return w;
}

int checkpoints_logged(const fs::path& log) {
  std::ifstream in(log);
  int n = 0;
  for (std::string line; std::getline(in, line);)
    n += line.find("\"type\":\"checkpoint\"") != std::string::npos ? 1 : 0;
  return n;
}

bool has_ended(pid_t pid) {
  siginfo_t info{};
  return ::waitid(P_PID, id_t(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid != 0;
}

// Polls the run's log until it holds more than `after` checkpoint records or the process
// has ended; returns how many it holds.
int wait_for_checkpoints(const fs::path& log, int after, pid_t pid) {
  for (int i = 0; i < 2400; ++i) {
    const int n = checkpoints_logged(log);
    if (n > after || has_ended(pid)) return n;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return -1;
}

// One run hit in turn by SIGKILL during training (checkpoints every step, so often mid-write),
// SIGTERM during start-up and SIGTERM during training or validation, then resumed to the end;
// it must end bit-identical to an unbroken run (trained alongside, to save time).
TEST(Faults, KillAndTermLoseNothingAndResumeBitIdentical) {
  const fs::path out = temp_dir("fault-signals");
  const int steps = 8;
  auto with_val = [&](const fs::path& run) {
    json j = config(run, steps);
    j["val"] = {{"kind", "synth"}, {"root", reliability_synth().string()}, {"split", "train"}};
    j["val_interval"] = 2;
    return j;
  };
  const fs::path ref_cfg = write_config(out, "ref.json", with_val(out / "ref"));
  Proc ref = spawn(fmt::format("train --config {} --quiet", q(ref_cfg)), out / "ref.log");
  const fs::path cfg = write_config(out, "c.json", with_val(out / "run"));
  const fs::path ckdir = out / "run" / "checkpoints", last = ckdir / "last.safetensors";
  const fs::path log = out / "run" / "log.jsonl";
  occ::Rng rng(7);

  // SIGKILL a random moment after the first checkpoint.
  Proc a = spawn(fmt::format("train --config {} --quiet", q(cfg)), out / "a.log");
  ASSERT_GT(wait_for_checkpoints(log, 0, a.pid), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(rng.uniform_int(0, 699)));
  ::kill(a.pid, SIGKILL);
  Ended ea = wait_for(a);
  ASSERT_EQ(ea.signal, SIGKILL) << "finished before the kill:\n" << ea.out;
  ASSERT_NO_THROW(read_safetensors(last)) << "SIGKILL broke last.safetensors";
  const int64_t killed_at = step_of(last);

  // SIGTERM during start-up: nothing trained, nothing lost.
  Proc b = spawn(fmt::format("train --config {} --resume", q(cfg)), out / "b.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(b.pid, SIGTERM);
  Ended eb = wait_for(b);
  if (eb.signal != SIGTERM) {  // else it came before the handlers: nothing was written either
    EXPECT_EQ(eb.exit, 128 + SIGTERM) << eb.out;
    EXPECT_NE(eb.out.find(fmt::format("stopped at step {} (signal)", killed_at)), std::string::npos)
        << eb.out;
  }
  EXPECT_EQ(step_of(last), killed_at);

  // SIGTERM a random moment after the next checkpoint (training, validation or a write).
  const int before = checkpoints_logged(log);
  Proc c = spawn(fmt::format("train --config {} --resume", q(cfg)), out / "c.log");
  ASSERT_GT(wait_for_checkpoints(log, before, c.pid), before);
  std::this_thread::sleep_for(std::chrono::milliseconds(rng.uniform_int(0, 699)));
  ::kill(c.pid, SIGTERM);
  Ended ec = wait_for(c);
  if (ec.exit != 0) {  // 0: it finished first
    ASSERT_EQ(ec.exit, 128 + SIGTERM) << ec.out;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(ec.out, m, std::regex(R"(stopped at step (\d+) \(signal\))")))
        << ec.out;
    EXPECT_EQ(step_of(last), std::stoll(m[1])) << ec.out;
  }
  EXPECT_TRUE(temporaries(ckdir).empty());

  // A stale temporary (as a kill mid-write leaves) goes at the next start.
  const fs::path stale = ckdir / ".last.safetensors.tmp999999999";
  std::ofstream(stale) << "partial";
  Ended fin =
      wait_for(spawn(fmt::format("train --config {} --quiet --resume", q(cfg)), out / "fin.log"));
  ASSERT_EQ(fin.exit, 0) << fin.out;
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_NE(fin.out.find("removed 1 partial checkpoint file"), std::string::npos) << fin.out;
  Ended er = wait_for(ref);
  ASSERT_EQ(er.exit, 0) << er.out;
  EXPECT_EQ(step_of(last), steps);
  EXPECT_EQ(weights(last), weights(out / "ref" / "checkpoints" / "last.safetensors"))
      << "a run killed, stopped and resumed must end bit-identical to an unbroken one";
}

// A copy of the fixtures' synthetic set with one frame overwritten by garbage.
fs::path corrupt_set(const fs::path& out) {
  const fs::path dir = out / "synth";
  fs::copy(reliability_synth(), dir, fs::copy_options::recursive);
  std::ofstream(dir / "data" / "00004_img1.ppm", std::ios::trunc) << "P6\n72 72\n255\n";
  return dir;
}

TEST(Faults, CorruptSampleSavesTheStepsDoneThenFails) {
  const fs::path out = temp_dir("fault-sample");
  const fs::path data = corrupt_set(out);
  json j = config(out / "run", 9);
  j["train"][0]["root"] = data.string();
  j["checkpoint_interval"] = 100;  // only the error's own checkpoint
  const fs::path cfg = write_config(out, "c.json", j);
  j["skip_bad_samples"] = true;
  j["out_dir"] = (out / "skip").string();
  const fs::path cfg2 = write_config(out, "c2.json", j);
  Proc pa = spawn(fmt::format("train --config {} --quiet", q(cfg)), out / "a.log");
  Proc pb = spawn(fmt::format("train --config {} --quiet", q(cfg2)), out / "b.log");
  Ended e = wait_for(pa), s = wait_for(pb);
  EXPECT_EQ(e.exit, 1) << e.out;
  EXPECT_NE(e.out.find("00004_img1.ppm"), std::string::npos) << e.out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(e.out, m, std::regex(R"(saved the checkpoint of step (\d+))")))
      << e.out;
  EXPECT_EQ(step_of(out / "run" / "checkpoints" / "last.safetensors"), std::stoll(m[1]));

  EXPECT_EQ(s.exit, 0) << s.out;
  const std::string warn = "skipped a sample that cannot be read";
  const size_t first = s.out.find(warn);
  EXPECT_NE(first, std::string::npos) << s.out;
  EXPECT_EQ(s.out.find(warn, first + 1), std::string::npos) << "warned more than once:\n" << s.out;
  std::ifstream log(out / "skip" / "log.jsonl");
  std::string all((std::istreambuf_iterator<char>(log)), {});
  EXPECT_NE(all.find("\"bad_sample\""), std::string::npos);
}

TEST(Faults, DeviceErrorKeepsTheLastGoodCheckpoint) {
  const fs::path out = temp_dir("fault-device");
  const fs::path cfg = write_config(out, "c.json", config(out / "run", 6));
  Ended e =
      wait_for(spawn(fmt::format("train --config {} --quiet --inject-fault device-lost@3", q(cfg)),
                     out / "a.log"));
  EXPECT_EQ(e.exit, 1) << e.out;
  EXPECT_NE(e.out.find("VK_ERROR_DEVICE_LOST"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("The last good checkpoint is"), std::string::npos) << e.out;
  EXPECT_EQ(step_of(out / "run" / "checkpoints" / "last.safetensors"), 3);
}

TEST(Faults, FullOutputFolderFailsWithoutPartialFiles) {
  // A full disk as the writer meets it: a write that fails partway. The shell caps the size
  // of any file the run writes (ulimit -f, 512 blocks: 256 or 512 KiB, below the 1.1 MB
  // checkpoint, above the config and the log) and ignores SIGXFSZ, so write() fails with
  // EFBIG. No mount and no root needed.
  const fs::path out = temp_dir("fault-full");
  const fs::path cfg = write_config(out, "c.json", config(out / "run", 40));
  Ended e = wait_for(spawn(fmt::format("train --config {} --quiet", q(cfg)), out / "a.log",
                           "trap '' XFSZ; ulimit -f 512; "));
  EXPECT_EQ(e.exit, 1) << e.out;
  EXPECT_NE(e.out.find("File too large"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("step-00000001.safetensors"), std::string::npos) << e.out;
  EXPECT_TRUE(temporaries(out / "run" / "checkpoints").empty());
  const fs::path last = out / "run" / "checkpoints" / "last.safetensors";
  if (fs::exists(last)) {
    EXPECT_NO_THROW(read_safetensors(last));
  }
}

// A folder this process cannot write into: a read-only tmpfs where mounting is allowed,
// else a folder of mode 0555 (enough for a user who is not root), else (root without
// mount) a folder under a regular file. `why` is the error each gives.
fs::path unwritable_folder(const fs::path& out, std::string& why) {
  const fs::path mnt = out / "mnt";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", MS_RDONLY, "size=64k") == 0) {
    why = "Read-only file system";
    return mnt;
  }
  if (::geteuid() != 0) {
    fs::permissions(mnt, fs::perms(0555));
    why = "Permission denied";
    return mnt;
  }
  std::ofstream(out / "afile") << "a regular file\n";
  why = "Not a directory";
  return out / "afile";
}

TEST(Faults, ReadOnlyOutputFolderFailsBeforeTraining) {
  const fs::path out = temp_dir("fault-ro");
  std::string why;
  const fs::path ro = unwritable_folder(out, why);
  const fs::path cfg = write_config(out, "c.json", config(ro / "run", 4));
  Ended e = wait_for(spawn(fmt::format("train --config {}", q(cfg)), out / "a.log"));
  EXPECT_EQ(e.exit, 1) << e.out;
  EXPECT_NE(e.out.find(why), std::string::npos) << e.out;
  EXPECT_NE(e.out.find((ro / "run").string()), std::string::npos) << e.out;
  EXPECT_EQ(e.out.find("stage1 ["), std::string::npos) << "trained before failing:\n" << e.out;
  ::umount((out / "mnt").c_str());
}

}  // namespace
}  // namespace occ::testing

// Every command the README documents works: each `occflow ...` it quotes names a subcommand
// and flags the CLI has (checked against --help), each script it names exists, and each
// row of its CLI table runs at a tiny size and writes what it promises. A README row with
// no run below fails the test, so the table and this file change together.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"
#include "tests/common/tiny_model.h"

namespace {
namespace fs = std::filesystem;

fs::path source_dir() {
  const char* s = std::getenv("OCCFLOW_SOURCE_DIR");
  return s && *s ? fs::path(s) : fs::path(OCCFLOW_BINARY_PATH).parent_path().parent_path();
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs a shell command; returns its exit status and, in *out, stdout and stderr together.
int run(const std::string& cmd, std::string* out = nullptr) {
  std::string all;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) all.append(buf.data(), n);
  const int rc = pclose(p);
  if (out) *out = all;
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// The inline code spans of the README that quote an occflow command line.
std::vector<std::string> quoted_commands(const std::string& md) {
  std::vector<std::string> cmds;
  const std::regex span("`([^`\\n]+)`");
  for (auto it = std::sregex_iterator(md.begin(), md.end(), span); it != std::sregex_iterator();
       ++it) {
    std::string s = (*it)[1];
    const size_t k = s.find("occflow ");
    if (k == std::string::npos) continue;
    if (k > 0 && s.compare(0, 7, "mpirun ") != 0 && s.compare(0, 6, "build/") != 0) continue;
    cmds.push_back(s.substr(k + 8));
  }
  return cmds;
}

// "bench train --preset P [--json F]" -> subcommands {bench, train}, flags {--preset, --json}.
void parse_command(const std::string& cmd, std::vector<std::string>& subs,
                   std::set<std::string>& flags) {
  std::string clean;
  for (char c : cmd) clean += (c == '[' || c == ']' || c == '|' || c == '(' || c == ')') ? ' ' : c;
  std::istringstream in(clean);
  std::string tok;
  bool in_subs = true;
  while (in >> tok) {
    if (in_subs && std::regex_match(tok, std::regex("[a-z][a-z-]*"))) {
      subs.push_back(tok);
      continue;
    }
    in_subs = false;
    std::smatch m;
    if (std::regex_match(tok, m, std::regex("(--?[a-z][a-z0-9-]*)(=.*)?")) && tok != "-o" &&
        tok != "-np")
      flags.insert(m[1]);
    else if (tok == "-o")
      flags.insert("-o");
  }
  // Only the first words that are subcommands (occflow bench ops FILE: not FILE).
  static const std::set<std::string> known = {
      "demo", "train",   "infer",       "eval",  "plot", "synth", "layered", "render",
      "info", "devices", "conformance", "bench", "ops",  "infer", "export"};
  while (!subs.empty() && !known.count(subs.back())) subs.pop_back();
  if (subs.size() > 2 || (subs.size() == 2 && subs[0] != "bench")) subs.resize(1);
}

TEST(Readme, EveryQuotedCommandAndFlagExists) {
  const std::string md = read_file(source_dir() / "README.md");
  ASSERT_FALSE(md.empty()) << "README.md not found under " << source_dir();
  const std::string bin = occ::testing::occflow_binary();
  std::map<std::string, std::string> help;  // subcommand path -> its --help
  size_t checked = 0;
  for (const std::string& cmd : quoted_commands(md)) {
    std::vector<std::string> subs;
    std::set<std::string> flags;
    parse_command(cmd, subs, flags);
    if (subs.empty()) continue;
    std::string path;
    for (const auto& s : subs) path += (path.empty() ? "" : " ") + s;
    if (!help.count(path)) {
      std::string out;
      EXPECT_EQ(run(bin + " " + path + " --help", &out), 0)
          << "README quotes `occflow " << cmd << "`, but `occflow " << path << "` is no command";
      help[path] = out;
    }
    for (const std::string& f : flags) {
      const std::regex has("(^|[ ,])" + f + "([ ,=]|$)", std::regex::multiline);
      EXPECT_TRUE(std::regex_search(help[path], has))
          << "README quotes `occflow " << cmd << "`: `occflow " << path << "` has no " << f;
      ++checked;
    }
  }
  std::printf("%zu quoted commands, %zu flags checked against --help\n", help.size(), checked);
  EXPECT_GT(checked, 40u);
}

TEST(Readme, EveryNamedScriptExists) {
  const std::string md = read_file(source_dir() / "README.md");
  const std::regex script("((scripts|bench)/[a-z0-9_]+\\.(sh|py))");
  size_t n = 0;
  for (auto it = std::sregex_iterator(md.begin(), md.end(), script); it != std::sregex_iterator();
       ++it, ++n) {
    const fs::path p = source_dir() / std::string((*it)[1]);
    EXPECT_TRUE(fs::is_regular_file(p)) << "README names " << (*it)[1] << ", which is missing";
    if (p.extension() == ".sh") {
      EXPECT_TRUE((fs::status(p).permissions() & fs::perms::owner_exec) != fs::perms::none)
          << p << " is not executable";
    }
  }
  EXPECT_GT(n, 5u);
}

// The CLI table's rows: the first cell's command, as "sub" or "sub --flag" for the rows that
// document a mode of the same subcommand.
std::vector<std::string> table_rows(const std::string& md) {
  std::vector<std::string> rows;
  const size_t start = md.find("## The CLI");
  const size_t end = md.find("\n## ", start + 4);
  std::istringstream in(md.substr(start, end - start));
  std::string line;
  const std::regex row("^\\| `([^`]+)` \\|.*");
  while (std::getline(in, line)) {
    std::smatch m;
    if (!std::regex_match(line, m, row)) continue;
    std::string c = m[1];
    std::vector<std::string> subs;
    std::set<std::string> flags;
    if (c.rfind("occflow ", 0) == 0 || c.rfind("mpirun", 0) == 0) {
      parse_command(c.substr(c.find("occflow ") + 8), subs, flags);
      std::string key = c.rfind("mpirun", 0) == 0 ? "mpirun " : "";
      for (const auto& s : subs) key += (key.empty() || key == "mpirun " ? "" : " ") + s;
      if (key == "infer" && flags.count("--frames")) key += " --frames";
      if (key == "train" && flags.count("--ranks")) key += " --ranks";
      if ((key == "infer" || key == "eval") && flags.count("--adapt")) key += " --adapt";
      rows.push_back(key);
    } else {
      rows.push_back(c);  // a script
    }
  }
  return rows;
}

class ReadmeRuns : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(occ::testing::temp_dir("readme"));
    bin_ = new std::string(occ::testing::occflow_binary());
  }
  static std::string sh(const std::string& args, int expect = 0) {
    std::string out;
    const int rc = run(*bin_ + " " + args, &out);
    EXPECT_EQ(rc, expect) << "occflow " << args << "\n" << out;
    return out;
  }
  static fs::path d(const std::string& p) { return *dir_ / p; }
  static inline fs::path* dir_ = nullptr;
  static inline std::string* bin_ = nullptr;
};

TEST_F(ReadmeRuns, EveryTableRowRunsAtATinySize) {
  const std::string md = read_file(source_dir() / "README.md");
  const std::vector<std::string> rows = table_rows(md);
  ASSERT_GT(rows.size(), 10u);
  auto exists = [](const fs::path& p) { EXPECT_TRUE(fs::exists(p)) << p << " was not written"; };
  const std::string img1 = d("synth/data/00001_img1.ppm").string();
  const std::string img2 = d("synth/data/00001_img2.ppm").string();
  const std::string model = d("model.safetensors").string();
  // In dependency order: the data, a trained tiny model, then everything that uses them.
  const std::vector<std::pair<std::string, std::function<void()>>> runs = {
      {"synth",
       [&] {
         sh("synth --out " + d("synth").string() + " --count 4 --size 64x64 --seed 3");
         exists(d("synth/synth.json"));
       }},
      {"layered",
       [&] {
         sh("layered --photos " + d("synth/data").string() + " --out " + d("layered").string() +
            " --count 2 --size 64x64");
         exists(d("layered/layered.json"));
       }},
      {"train",
       [&] {
         const std::string cfg = std::string("{\"model\": ") + occ::testing::kTinyModelJson +
                                 ", \"crop\": [64, 64], \"batch\": 1, \"margin\": 0}";
         std::ofstream(d("tiny.json")) << cfg;
         sh("train --config " + d("tiny.json").string() +
            " --dataset synth:" + d("synth").string() + " --val synth:" + d("synth").string() +
            " --steps 2,0,0 --val-interval 2 --out " + d("run").string() + " --quiet");
         exists(d("run/checkpoints/last.safetensors"));
         exists(d("run/log.jsonl"));
       }},
      {"train --ranks",
       [&] {
         sh("train --config " + d("tiny.json").string() + " --dataset synth:" +
            d("synth").string() + " --val none --batch 2 --steps 1,0,0 --ranks 2 --out " +
            d("ranks").string() + " --quiet");
         exists(d("ranks/checkpoints/last.safetensors"));
       }},
      {"mpirun train",
       [&] {
         const char* mpirun = std::getenv("OCCFLOW_MPIRUN");
         if (!mpirun || !*mpirun) {
           std::printf("mpirun row: this build has no MPI (the dist tests cover it)\n");
           return;
         }
         std::string out;
         const int rc = run(std::string(mpirun) + " -np 1 --oversubscribe --allow-run-as-root " +
                                *bin_ + " train --config " + d("tiny.json").string() +
                                " --dataset synth:" + d("synth").string() +
                                " --val none --steps 1,0,0 --out " + d("mpi").string() + " --quiet",
                            &out);
         EXPECT_EQ(rc, 0) << out;
         exists(d("mpi/checkpoints/last.safetensors"));
       }},
      {"export",
       [&] {
         sh("export " + d("run/checkpoints/last.safetensors").string() + " -o " + model);
         exists(model);
       }},
      {"infer",
       [&] {
         sh("infer --model " + model + " " + img1 + " " + img2 + " -o " + d("f.flo").string() +
            " --png " + d("f.png").string() + " --kitti " + d("f_kitti.png").string() + " --occ " +
            d("occ.png").string() + " --backward " + d("b.flo").string() +
            " --max-tile-pixels 4096 --tile-overlap 16");
         for (const char* f : {"f.flo", "f.png", "f_kitti.png", "occ.png", "b.flo"}) exists(d(f));
       }},
      {"infer --frames",
       [&] {
         fs::create_directories(d("frames"));
         for (int i = 1; i <= 3; ++i)
           fs::copy_file(d("synth/data/0000" + std::to_string(i) + "_img1.ppm"),
                         d("frames/f" + std::to_string(i) + ".ppm"));
         sh("infer --model " + model + " --frames " + d("frames").string() + " --stride 1 --out " +
            d("seq").string() + " --out-video " + d("seq.avi").string());
         exists(d("seq.avi"));
       }},
      {"infer --adapt",
       [&] {
         std::ofstream(d("adapt.json")) << R"({"max_crop_pixels": 4096})";
         sh("infer --model " + model + " " + img1 + " " + img2 +
            " --adapt 2 --adapt-lr 1e-4 --adapt-config " + d("adapt.json").string() +
            " --adapt-seed 3 --no-early-stop --save-adapted " + d("adapted.safetensors").string() +
            " -o " + d("fa.flo").string());
         exists(d("adapted.safetensors"));
         exists(d("fa.flo"));
         sh("infer --model " + d("adapted.safetensors").string() + " --frames " +
            d("frames").string() + " --pairs 0:1 --adapt 1 --out " + d("seq-adapted").string());
         exists(d("seq-adapted/f1.flo"));
       }},
      {"eval --adapt",
       [&] {
         sh("eval --dataset synth --root " + d("synth").string() + " --model " + model +
            " --max-pairs 1 --adapt 0,2 --no-early-stop --adapt-log " + d("adapt.jsonl").string() +
            " --json " + d("eval-adapt.json").string());
         exists(d("adapt.jsonl"));
         exists(d("eval-adapt.json"));
       }},
      {"eval",
       [&] {
         sh("eval --dataset synth --root " + d("synth").string() + " --model " + model +
            " --method zero,farneback --json " + d("eval.json").string());
         exists(d("eval.json"));
       }},
      {"plot",
       [&] {
         sh("plot " + d("run/log.jsonl").string());
         exists(d("run/plot_loss.png"));
         sh("plot --compare a=" + d("run").string() + " b=" + d("run/log.jsonl").string() +
            " --out " + d("compare.png").string());
         exists(d("compare.png"));
       }},
      {"render",
       [&] {
         sh("render " + d("f.flo").string() + " -o " + d("r.png").string() +
            " --legend --arrows 16 --gt " + d("synth/data/00001_flow.flo").string() + " --panel " +
            img1);
         exists(d("r_panel.png"));
         sh("render " + img1 + " " + img2 + " -o " + d("r2.png").string() + " --model " + model);
         exists(d("r2_panel.png"));
       }},
      {"info", [&] { sh("info --preset lite --size 64x64"); }},
      {"devices", [&] { EXPECT_NE(sh("devices").find("llvmpipe"), std::string::npos); }},
      {"conformance", [&] { sh("conformance --quick --filter copy"); }},
      {"bench ops",
       [&] {
         // The loss suite is the one that broke unnoticed (issue 34); --quick runs them all
         // in the ops test's time budget elsewhere, here the two that share the loss norm.
         sh("bench ops --quick --repeats 1 --filter loss --json " + d("ops.json").string());
         exists(d("ops.json"));
       }},
      {"bench train",
       [&] {
         sh("bench train --preset lite --batch 1 --size 64x64 --warmup 1 --repeats 1 --json " +
            d("train.json").string());
         exists(d("train.json"));
       }},
      {"bench infer", [&] { sh("bench infer --preset lite --size 64x64"); }},
      {"demo",
       [&] {
         sh("demo --out " + d("demo").string() +
            " --train-pairs 4 --val-pairs 1 --steps 2 --quiet");
         exists(d("demo/checkpoints/last.safetensors"));
       }},
      {"bench/compare.sh",
       [&] {
         // It needs python3-torch, which is not a dependency of the project (docs/BENCH.md)
         // and takes minutes: here the script must exist and parse.
         std::string out;
         EXPECT_EQ(run("bash -n " + (source_dir() / "bench/compare.sh").string(), &out), 0) << out;
       }},
      {"bench/cpu_peak.c",
       [&] {
#if defined(__x86_64__)
         // README's build line, then a short run (its loops are x86-64 assembly).
         std::string out;
         const std::string exe = d("cpu_peak").string();
         ASSERT_EQ(run("cc -O2 -Wall -Wextra -Werror -mavx512f " +
                           (source_dir() / "bench/cpu_peak.c").string() + " -o " + exe,
                       &out),
                   0)
             << out;
         ASSERT_EQ(run(exe + " 20000", &out), 0) << out;
         EXPECT_NE(out.find("ymm fma"), std::string::npos) << out;
         EXPECT_NE(out.find("GFLOP/s a core"), std::string::npos) << out;
         EXPECT_NE(run(exe + " 0", &out), 0) << "a bad count was accepted: " << out;
#endif
       }},
  };
  std::set<std::string> covered;
  for (const auto& [name, fn] : runs) {
    SCOPED_TRACE(name);
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    std::printf("%-16s %5.1f s\n", name.c_str(),
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    covered.insert(name);
  }
  for (const std::string& r : rows)
    EXPECT_TRUE(covered.count(r)) << "README's CLI table documents `" << r
                                  << "`, which this test does not run";
}

}  // namespace

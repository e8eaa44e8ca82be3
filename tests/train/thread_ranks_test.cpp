// Ranks as threads of one process (dist::run_thread_ranks, `occflow train --ranks N`): the
// collectives give every rank the same bits, the gradient sum in MPI's rank order; an error
// on one rank ends the others' waits; a stop request ends a wait after the grace period.
// End to end, two thread ranks' first training step agrees with one process's.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "base/rng.h"
#include "dist/communicator.h"
#include "engine/io/safetensors.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"
#include "tests/common/tiny_model.h"

// (A named namespace: the unity build joins this folder's files.)
namespace thread_ranks_test {

namespace fs = std::filesystem;
using occ::dist::Communicator;

// Rank r's values: magnitudes far apart, so that a sum in any other order rounds otherwise.
std::vector<float> rank_values(int r, size_t n) {
  occ::Rng rng(100 + uint64_t(r));
  std::vector<float> v(n);
  for (auto& x : v) x = float(rng.uniform(-1, 1) * std::pow(10.0, 3 * r - 4));
  return v;
}

TEST(ThreadRanks, TheSumIsMpisRankOrderOnEveryRankAndTheOtherCollectivesAgree) {
  for (int ranks : {1, 2, 3}) {
    const size_t n = 1001;  // slices of unequal length
    std::vector<float> want(n);
    for (size_t i = 0; i < n; ++i) {
      float s = rank_values(0, n)[i];
      for (int r = 1; r < ranks; ++r) s += rank_values(r, n)[i];
      want[i] = s;
    }
    std::mutex m;
    std::map<int, std::vector<float>> sums;
    std::map<int, std::vector<double>> gathered;
    std::map<int, std::vector<std::string>> names;
    std::map<int, uint64_t> seeds;
    occ::dist::run_thread_ranks(ranks, [&](Communicator& c) {
      EXPECT_EQ(c.size(), ranks);
      EXPECT_EQ(c.local_size(), ranks);
      EXPECT_EQ(c.local_rank(), c.rank());
      for (int rep = 0; rep < 3; ++rep) {  // the buffers are reused from call to call
        std::vector<float> v = rank_values(c.rank(), n);
        c.sum_in_rank_order(v);
        if (rep == 2) {
          std::lock_guard<std::mutex> l(m);
          sums[c.rank()] = v;
        }
      }
      const double mine[2] = {double(c.rank()), 10.0 + c.rank()};
      auto g = c.all_gather(std::span<const double>(mine, 2));
      auto s = c.all_gather(std::string(size_t(c.rank()) + 1, char('a' + c.rank())));
      uint64_t seed = c.is_root() ? 1234 : 0;
      c.broadcast(&seed, sizeof seed);
      std::lock_guard<std::mutex> l(m);
      gathered[c.rank()] = g;
      names[c.rank()] = s;
      seeds[c.rank()] = seed;
    });
    ASSERT_EQ(int(sums.size()), ranks);
    for (int r = 0; r < ranks; ++r) {
      SCOPED_TRACE("ranks " + std::to_string(ranks) + ", rank " + std::to_string(r));
      EXPECT_EQ(0, std::memcmp(sums[r].data(), want.data(), n * sizeof(float)));
      ASSERT_EQ(gathered[r].size(), size_t(2 * ranks));
      for (int q = 0; q < ranks; ++q) {
        EXPECT_EQ(gathered[r][size_t(2 * q)], q);
        EXPECT_EQ(gathered[r][size_t(2 * q + 1)], 10.0 + q);
        EXPECT_EQ(names[r][size_t(q)], std::string(size_t(q) + 1, char('a' + q)));
      }
      EXPECT_EQ(seeds[r], 1234u);
    }
  }
}

TEST(ThreadRanks, AnErrorOnOneRankEndsTheOthersWaitsAndIsRethrown) {
  std::atomic<int> ended{0};
  try {
    occ::dist::run_thread_ranks(3, [&](Communicator& c) {
      if (c.rank() == 1) throw std::runtime_error("rank 1 cannot read its batch");
      std::vector<float> v(10, 1.0f);
      try {
        c.sum_in_rank_order(v);  // rank 1 never arrives
      } catch (...) {
        ++ended;
        throw;
      }
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "rank 1 cannot read its batch");
  }
  EXPECT_EQ(ended.load(), 2);
}

TEST(ThreadRanks, AStopRequestEndsAWaitAfterTheGracePeriod) {
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(
      occ::dist::run_thread_ranks(2,
                                  [&](Communicator& c) {
                                    c.set_stop_probe([] { return true; });
                                    c.set_grace_seconds(0.2);
                                    if (c.rank() == 1) {
                                      // Busy past the grace period, then arrives.
                                      std::this_thread::sleep_for(std::chrono::milliseconds(1500));
                                    }
                                    std::vector<float> v(4, 1.0f);
                                    c.sum_in_rank_order(v);
                                  }),
      occ::dist::PeerTimeout);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(s, 5.0);
}

std::map<std::string, std::vector<float>> tensors(const fs::path& ckpt) {
  std::map<std::string, std::vector<float>> out;
  for (const auto& t : occ::read_safetensors(ckpt).tensors) out[t.name] = t.data;
  return out;
}

int sh(const std::string& cmd, std::string* out) {
  const std::string file = "/tmp/occflow-thread-ranks-test.out";
  const int rc = std::system((cmd + " > " + file + " 2>&1").c_str());
  std::ifstream f(file);
  *out = std::string((std::istreambuf_iterator<char>(f)), {});
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// One step of a tiny model with the refinement and every normalised term (batch 2: a
// sample a rank): two thread ranks' weights and Adam moments are one process's to float
// rounding (the gradients summed in another order), and two thread ranks twice are
// bit-identical.
TEST(ThreadRanks, TwoRanksFirstStepIsOneProcesssAndRepeats) {
  const fs::path d = occ::testing::temp_dir("thread-ranks");
  const std::string bin = occ::testing::occflow_binary();
  std::string out;
  ASSERT_EQ(
      sh(bin + " synth --out " + (d / "synth").string() + " --count 4 --size 80x80 --seed 3", &out),
      0)
      << out;
  const fs::path cfg = d / "cfg.json";
  std::ofstream(cfg) << R"({"model": )" << occ::testing::kTinyModelJson << R"(,
       "crop": [64, 64], "batch": 2, "seed": 7, "loader_threads": 1, "val": null,
       "train": [{"kind": "synth", "root": ")"
                     << (d / "synth").string() << R"(", "split": "train"}],
       "stages": [{"name": "s", "steps": 1, "lr": 1e-4, "refine": true, "inpainting": true,
                   "exclude_occlusion": true}]})";
  auto train = [&](const std::string& name, const std::string& flags) {
    fs::remove_all(d / name);
    EXPECT_EQ(sh(bin + " train --quiet --config " + cfg.string() + " --out " + (d / name).string() +
                     flags,
                 &out),
              0)
        << out;
    return tensors(d / name / "checkpoints" / "last.safetensors");
  };
  const auto one = train("np1", ""), two = train("threads2", " --ranks 2"),
             again = train("threads2-again", " --ranks 2");
  EXPECT_TRUE(two == again) << "two thread ranks twice differ";
  ASSERT_EQ(one.size(), two.size());
  // The gradients differ by float32 rounding (each rank sums its sample, then the ranks
  // add): the weights and Adam's first moment (linear in the gradient) to 1e-5, its second
  // moment (the gradient squared: twice the relative rounding) to 2e-5.
  double worst = 0, worst_v = 0;
  std::string which, which_v;
  for (const auto& [name, a] : one) {
    const auto& b = two.at(name);
    ASSERT_EQ(a.size(), b.size()) << name;
    double dd = 0, nn = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      dd += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
      nn += double(a[i]) * a[i];
    }
    const double r = std::sqrt(dd) / std::max(std::sqrt(nn), 1e-30);
    const bool v = name.rfind("adam.v.", 0) == 0;
    double& w = v ? worst_v : worst;
    if (r > w) w = r, (v ? which_v : which) = name;
  }
  std::printf(
      "first step, 1 rank vs 2 thread ranks: worst relative difference %.3g (%s); of Adam's "
      "second moments %.3g (%s)\n",
      worst, which.c_str(), worst_v, which_v.c_str());
  EXPECT_LT(worst, 1e-5) << which;
  EXPECT_LT(worst_v, 2e-5) << which_v;
  // The run said it ran on two ranks (its start record), with the collectives' traffic.
  std::ifstream log(d / "threads2" / "log.jsonl");
  bool ranks2 = false, traffic = false;
  for (std::string line; std::getline(log, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j["type"] == "start") ranks2 = j.value("ranks", 0) == 2;
    if (j["type"] == "train") traffic = j.value("comm_bytes", 0.0) > 0;
  }
  EXPECT_TRUE(ranks2);
  EXPECT_TRUE(traffic);
}

}  // namespace thread_ranks_test

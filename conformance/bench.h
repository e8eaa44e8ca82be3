#pragma once
// Op benchmarks (`occflow bench ops`): each op registers a bench suite that records its
// passes at training-like shapes and reports the median time and throughput. Benchmarks
// measure; they assert nothing.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/runtime/arena.h"
#include "engine/runtime/context.h"
#include "engine/runtime/recorder.h"

namespace occ::conf {

struct BenchResult {
  std::string op, pass;
  nlohmann::json params;  // shape fields: cin, cout, k, stride, dilation, batch, h, w, ...
  double median_ms = 0;
  double gflops = -1;  // < 0: not applicable
  double gbps = -1;
};

class BenchRun {
 public:
  BenchRun(Context& ctx, int repeats, bool quick);
  Context& ctx() { return ctx_; }
  Arena& arena() { return arena_; }
  bool quick() const { return quick_; }
  // Replays the recorded work after `warmup` runs; the median wall time of `repeats` runs
  // of rec.run(), in milliseconds.
  double time(Recorder& rec, int warmup = 2);
  // Adds a row; flops or bytes (per run) turn into GFLOP/s or GB/s.
  void add(const std::string& op, const std::string& pass, nlohmann::json params, double ms,
           double flops = -1, double bytes = -1);
  const std::vector<BenchResult>& results() const { return results_; }

 private:
  Context& ctx_;
  Arena arena_;
  int repeats_;
  bool quick_;
  std::vector<BenchResult> results_;
};

using BenchFn = std::function<void(BenchRun&)>;
struct BenchSuite {
  std::string name;
  BenchFn fn;
};
std::vector<BenchSuite>& bench_suites();
struct BenchRegistrar {
  BenchRegistrar(const char* name, BenchFn fn) { bench_suites().push_back({name, std::move(fn)}); }
};

}  // namespace occ::conf

#define OCCFLOW_BENCH_SUITE(name)                                                         \
  static void occflow_bench_##name(occ::conf::BenchRun& run);                             \
  static occ::conf::BenchRegistrar occflow_bench_reg_##name(#name, occflow_bench_##name); \
  static void occflow_bench_##name(occ::conf::BenchRun& run)

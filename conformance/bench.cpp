#include "conformance/bench.h"

#include <algorithm>
#include <chrono>

namespace occ::conf {

BenchRun::BenchRun(Context& ctx, int repeats, bool quick)
    : ctx_(ctx), arena_(ctx, MemoryKind::Device, "bench"), repeats_(repeats), quick_(quick) {}

double BenchRun::time(Recorder& rec, int warmup) {
  for (int i = 0; i < warmup; ++i) rec.run();
  std::vector<double> ms;
  for (int i = 0; i < std::max(1, repeats_); ++i) {
    auto t0 = std::chrono::steady_clock::now();
    rec.run();
    auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

void BenchRun::add(const std::string& op, const std::string& pass, nlohmann::json params, double ms,
                   double flops, double bytes) {
  BenchResult r{op, pass, std::move(params), ms, -1, -1};
  if (flops > 0 && ms > 0) r.gflops = flops / (ms * 1e-3) / 1e9;
  if (bytes > 0 && ms > 0) r.gbps = bytes / (ms * 1e-3) / 1e9;
  results_.push_back(std::move(r));
}

std::vector<BenchSuite>& bench_suites() {
  static std::vector<BenchSuite> s;
  return s;
}

}  // namespace occ::conf

#include "conformance/bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>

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
  // With OCCFLOW_PROFILE_DISPATCHES=1: the last run's time per kernel on stderr (tuning).
  std::map<std::string, std::pair<double, int>> per_kernel;
  for (const DispatchTime& d : rec.dispatch_times()) {
    per_kernel[d.kernel].first += d.ms;
    per_kernel[d.kernel].second += 1;
  }
  for (const auto& [k, t] : per_kernel)
    std::fprintf(stderr, "  %-28s %9.3f ms  %d dispatches\n", k.c_str(), t.first, t.second);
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

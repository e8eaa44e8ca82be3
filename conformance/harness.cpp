#include "conformance/harness.h"

#include <cmath>
#include <limits>

#include "engine/runtime/transfer.h"

namespace occ::conf {

SuiteRun::SuiteRun(Context& ctx, std::string suite, uint64_t seed, bool quick)
    : ctx_(ctx),
      suite_(std::move(suite)),
      rng_(seed),
      quick_(quick),
      arena_(ctx, MemoryKind::Device, "conformance " + suite_) {}

void SuiteRun::record(const std::string& op, const std::string& pass, const std::string& shape,
                      double error, double tol, const std::string& note) {
  CaseResult r{suite_, op, pass, shape, error, tol, false, note};
  r.ok = std::isfinite(error) && error <= tol;
  results_.push_back(r);
}

Tensor SuiteRun::input(const ref::RefTensor& values, int pad_c) {
  Shape s = values.s;
  Tensor t;
  if (pad_c > 0) {
    Tensor big = arena_.tensor(Shape{s.n, s.c + 2 * pad_c, s.h, s.w});
    fill(ctx_, big, std::numeric_limits<float>::quiet_NaN());  // neighbours must not be read
    t = big.channels(pad_c, s.c);
  } else {
    t = arena_.tensor(s);
  }
  upload(ctx_, t, values.to_float());
  return t;
}

Tensor SuiteRun::output(Shape s, int pad_c) {
  Tensor t;
  if (pad_c > 0) {
    Tensor big = arena_.tensor(Shape{s.n, s.c + 2 * pad_c, s.h, s.w});
    fill(ctx_, big, 12345.0f);  // the neighbours keep this value: checked by callers if needed
    t = big.channels(pad_c, s.c);
  } else {
    t = arena_.tensor(s);
  }
  fill(ctx_, t, std::numeric_limits<float>::quiet_NaN());
  return t;
}

std::vector<float> SuiteRun::read(const Tensor& t) {
  return download(ctx_, t);
}

std::vector<Suite>& suites() {
  static std::vector<Suite> s;
  return s;
}

std::vector<std::string> suite_names() {
  std::vector<std::string> n;
  for (auto& s : suites()) n.push_back(s.name);
  return n;
}

std::vector<CaseResult> run_suites(Context& ctx, const std::string& filter, bool quick,
                                   uint64_t seed) {
  std::vector<CaseResult> all;
  for (auto& s : suites()) {
    if (!filter.empty() && s.name.find(filter) == std::string::npos) continue;
    SuiteRun run(ctx, s.name, seed, quick);
    try {
      s.fn(run);
    } catch (const std::exception& e) {
      run.record(s.name, "error", "-", std::numeric_limits<double>::infinity(), kDefaultTol,
                 e.what());
    }
    all.insert(all.end(), run.results().begin(), run.results().end());
  }
  return all;
}

}  // namespace occ::conf

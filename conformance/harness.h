#pragma once
// The conformance harness: each op registers a suite that runs its shaders on random
// inputs over swept shapes and records, per case, the worst relative error against the
// double-precision CPU reference. ctest (tests/ops) and `occflow conformance` both run
// every registered suite.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/runtime/arena.h"
#include "engine/runtime/context.h"
#include "reference/ref_tensor.h"

namespace occ::conf {

constexpr double kDefaultTol = 1e-4;

struct CaseResult {
  std::string suite, op, pass, shape;
  double error = 0, tol = kDefaultTol;
  bool ok = false;
  std::string note;
};

class SuiteRun {
 public:
  SuiteRun(Context& ctx, std::string suite, uint64_t seed, bool quick);
  Context& ctx() { return ctx_; }
  ref::Rng& rng() { return rng_; }
  // Quick mode (validation layer on): fewer and smaller cases, the same coverage classes.
  bool quick() const { return quick_; }
  Arena& arena() { return arena_; }

  // Records one comparison; ok when error <= tol (a NaN error is never ok).
  void record(const std::string& op, const std::string& pass, const std::string& shape,
              double error, double tol = kDefaultTol, const std::string& note = "");
  const std::vector<CaseResult>& results() const { return results_; }

  // A device tensor holding `values`, optionally as a channel slice of a bigger tensor
  // (`pad_c` extra channels before and after) to exercise views.
  Tensor input(const ref::RefTensor& values, int pad_c = 0);
  // A NaN-poisoned output tensor (a view when pad_c > 0), so unwritten elements fail.
  Tensor output(Shape s, int pad_c = 0);
  std::vector<float> read(const Tensor& t);

 private:
  Context& ctx_;
  std::string suite_;
  ref::Rng rng_;
  bool quick_;
  Arena arena_;
  std::vector<CaseResult> results_;
};

using SuiteFn = std::function<void(SuiteRun&)>;
struct Suite {
  std::string name;
  SuiteFn fn;
};
std::vector<Suite>& suites();
struct SuiteRegistrar {
  SuiteRegistrar(const char* name, SuiteFn fn) { suites().push_back({name, std::move(fn)}); }
};

// Runs the suites whose name contains `filter` (all when empty).
std::vector<CaseResult> run_suites(Context& ctx, const std::string& filter, bool quick,
                                   uint64_t seed = 20261213);
std::vector<std::string> suite_names();

}  // namespace occ::conf

#define OCCFLOW_CONFORMANCE_SUITE(name)                                                   \
  static void occflow_suite_##name(occ::conf::SuiteRun& run);                             \
  static occ::conf::SuiteRegistrar occflow_suite_reg_##name(#name, occflow_suite_##name); \
  static void occflow_suite_##name(occ::conf::SuiteRun& run)

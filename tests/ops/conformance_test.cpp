// Runs every registered conformance suite (conformance/*_cases.cpp) on lavapipe: each
// suite is one test; every case must be within its tolerance. With OCCFLOW_VALIDATE=1 the
// Khronos validation layer is on and any message fails the test.
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>

#include "conformance/harness.h"
#include "engine/runtime/context.h"
#include "tests/common/test_context.h"

namespace {

occ::Context& context() {
  return occ::testing::context();
}

bool quick() {
  const char* q = std::getenv("OCCFLOW_CONFORMANCE_QUICK");
  return q && *q && std::string(q) != "0";
}

class Conformance : public ::testing::TestWithParam<std::string> {};

TEST_P(Conformance, MatchesReference) {
  auto& ctx = context();
  uint64_t before = ctx.validation_messages();
  auto results = occ::conf::run_suites(ctx, GetParam(), quick());
  int checked = 0;
  for (const auto& r : results) {
    if (r.suite != GetParam()) continue;
    ++checked;
    EXPECT_TRUE(r.ok) << r.op << " " << r.pass << " [" << r.shape << "] error " << r.error
                      << " > tol " << r.tol << (r.note.empty() ? "" : " (" + r.note + ")");
  }
  EXPECT_GT(checked, 0) << "suite ran no case";
  EXPECT_EQ(ctx.validation_messages(), before) << "validation layer reported messages";
}

INSTANTIATE_TEST_SUITE_P(Ops, Conformance, ::testing::ValuesIn(occ::conf::suite_names()),
                         [](const auto& info) { return info.param; });

TEST(ConformanceRegistry, HasSuites) {
  EXPECT_FALSE(occ::conf::suite_names().empty());
}

}  // namespace

#include "engine/ops/op_util.h"

#include <atomic>

namespace occ::ops {
namespace {
std::atomic<uint64_t> g_test_limit{0};
}

uint64_t binding_limit(const Context& ctx) {
  uint64_t limit = ctx.limits().maxStorageBufferRange - 256;
  const uint64_t t = g_test_limit.load();
  return t ? std::min(limit, t) : limit;
}

uint64_t set_binding_limit_for_tests(uint64_t bytes) {
  return g_test_limit.exchange(bytes);
}

}  // namespace occ::ops

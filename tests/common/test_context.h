#pragma once
// One lavapipe context per test process (device creation costs ~50 ms).
#include <memory>

#include "engine/runtime/context.h"

namespace occ::testing {

inline Context& context() {
  static std::unique_ptr<Context> ctx = [] {
    ContextOptions o;
    o.quiet = true;
    return std::make_unique<Context>(o);
  }();
  return *ctx;
}

}  // namespace occ::testing

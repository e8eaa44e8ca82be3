#pragma once
// The built `occflow` CLI for end-to-end tests: $OCCFLOW_BINARY when set (ctest sets it),
// else the path CMake compiled in, so the tests also run when started by hand.
#include <cstdlib>
#include <string>

namespace occ::testing {

inline std::string occflow_binary() {
  if (const char* b = std::getenv("OCCFLOW_BINARY"); b && *b) return b;
  return OCCFLOW_BINARY_PATH;
}

}  // namespace occ::testing

// libFuzzer target: the training config JSON (occflow train --config), through the same
// path as the CLI: parse, overlay on the defaults, validate. Only ConfigError (and the JSON
// parser's own errors) may come out; any other exception, crash or sanitizer report is a bug.
// The test suite compiles this file too (with OCCFLOW_FUZZ_NO_MAIN).
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>

#include "train/train_config.h"

namespace occ::fuzz {
inline int fuzz_train_config(const uint8_t* data, size_t size) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;
  }
  try {
    occ::train::TrainConfig c = occ::train::TrainConfig::from_json(j);
    // A config that passes must survive its own round trip.
    occ::train::TrainConfig again = occ::train::TrainConfig::from_json(c.to_json());
    if (again.to_json() != c.to_json()) __builtin_trap();
  } catch (const occ::net::ConfigError&) {
  }
  return 0;
}
}  // namespace occ::fuzz

#ifndef OCCFLOW_FUZZ_NO_MAIN
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return occ::fuzz::fuzz_train_config(data, size);
}
#endif

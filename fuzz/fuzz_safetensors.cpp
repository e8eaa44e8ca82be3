// libFuzzer target: the safetensors reader (checkpoints). Only FileError may come out of it;
// any other exception, crash or sanitizer report is a bug. The test suite compiles this file
// too (with OCCFLOW_FUZZ_NO_MAIN) and replays the seed corpus plus mutations.
#include <cstddef>
#include <cstdint>

#include "engine/io/safetensors.h"

namespace occ::fuzz {
inline int fuzz_safetensors(const uint8_t* data, size_t size) {
  try {
    occ::StFile f = occ::parse_safetensors(data, size, "fuzz.safetensors");
    (void)f;
  } catch (const occ::FileError&) {
  }
  return 0;
}
}  // namespace occ::fuzz

#ifndef OCCFLOW_FUZZ_NO_MAIN
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return occ::fuzz::fuzz_safetensors(data, size);
}
#endif

// libFuzzer target: the .flo parser. Only DataError may come out of it; any other
// exception, crash or sanitizer report is a bug. The test suite compiles this file too
// (with OCCFLOW_FUZZ_NO_MAIN) and replays the seed corpus plus mutations.
#include <cstddef>
#include <cstdint>

#include "data/flo_io.h"

namespace occ::fuzz {
inline int fuzz_flo(const uint8_t* data, size_t size) {
  // A smaller pixel cap than the default keeps each run's memory modest.
  occ::data::DecodeLimits lim;
  lim.max_pixels = int64_t(1) << 22;
  try {
    occ::data::FlowField f = occ::data::decode_flo(data, size, "fuzz.flo", lim);
    (void)f;
  } catch (const occ::data::DataError&) {
  }
  return 0;
}
}  // namespace occ::fuzz

#ifndef OCCFLOW_FUZZ_NO_MAIN
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return occ::fuzz::fuzz_flo(data, size);
}
#endif

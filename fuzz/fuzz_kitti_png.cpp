// libFuzzer target: the KITTI 16-bit flow PNG parser (header sniffing + OpenCV decode).
// Only DataError may come out of it.
#include <cstddef>
#include <cstdint>

#include "data/kitti_png.h"

namespace occ::fuzz {
inline int fuzz_kitti_png(const uint8_t* data, size_t size) {
  occ::data::DecodeLimits lim;
  lim.max_pixels = int64_t(1) << 22;
  try {
    occ::data::FlowField f = occ::data::decode_kitti_flow(data, size, "fuzz.png", lim);
    (void)f;
  } catch (const occ::data::DataError&) {
  }
  return 0;
}
}  // namespace occ::fuzz

#ifndef OCCFLOW_FUZZ_NO_MAIN
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return occ::fuzz::fuzz_kitti_png(data, size);
}
#endif

// libFuzzer target: the image reader (PNG / PNM / JPEG / BMP header checks, then OpenCV),
// as colour image and as mask. Only DataError may come out of it.
#include <cstddef>
#include <cstdint>

#include "data/image_io.h"

namespace occ::fuzz {
inline int fuzz_image(const uint8_t* data, size_t size) {
  occ::data::DecodeLimits lim;
  lim.max_pixels = int64_t(1) << 22;
  try {
    occ::data::Image img = occ::data::decode_image(data, size, "fuzz.img", lim);
    (void)img;
  } catch (const occ::data::DataError&) {
  }
  try {
    occ::data::Mask m = occ::data::decode_mask(data, size, "fuzz.img", lim);
    (void)m;
  } catch (const occ::data::DataError&) {
  }
  return 0;
}
}  // namespace occ::fuzz

#ifndef OCCFLOW_FUZZ_NO_MAIN
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return occ::fuzz::fuzz_image(data, size);
}
#endif

#include "data/types.h"

#include <algorithm>

namespace occ::data {

size_t FlowField::count_valid() const {
  return size_t(std::count_if(valid.begin(), valid.end(), [](uint8_t b) { return b != 0; }));
}

size_t Mask::count() const {
  return size_t(std::count_if(data.begin(), data.end(), [](uint8_t b) { return b != 0; }));
}

}  // namespace occ::data

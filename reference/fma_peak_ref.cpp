#include "reference/fma_peak_ref.h"

#include <cstddef>

namespace occ::ref {

std::vector<double> fma_peak(int64_t count, int chains, int64_t steps, double a, double b,
                             double seed_step) {
  std::vector<double> y(std::size_t(count), 0.0);
  for (int64_t i = 0; i < count; ++i)
    for (int c = 0; c < chains; ++c) {
      double x = double(i * chains + c) * seed_step;
      for (int64_t s = 0; s < steps; ++s) x = x * a + b;
      y[std::size_t(i)] += x;
    }
  return y;
}

}  // namespace occ::ref

#pragma once
// Double-precision reference of engine/ops/fma_peak.h.
#include <cstdint>
#include <vector>

namespace occ::ref {

// y[i] = sum over c < chains of x <- x * a + b run `steps` times from x = (i * chains + c) *
// seed_step.
std::vector<double> fma_peak(int64_t count, int chains, int64_t steps, double a, double b,
                             double seed_step);

}  // namespace occ::ref

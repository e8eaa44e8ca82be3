#pragma once
// Tick positions at round values for the training plots: decades (and 2, 5 between them
// when the range spans little more than one) on log axes, 1 / 2 / 5 x 10^k steps on linear
// ones. Separate from the drawing so it can be tested.
#include <string>
#include <vector>

namespace occ::train {

// Round tick values within [lo, hi] (linear: values; log: the values themselves, not
// their logarithms). At least 2 ticks for any non-empty range.
std::vector<double> linear_ticks(double lo, double hi, int max_ticks = 6);
std::vector<double> log_ticks(double lo, double hi);
// "0.01", "1", "1e+03": the shortest exact-looking label of a round value.
std::string tick_label(double v);

}  // namespace occ::train

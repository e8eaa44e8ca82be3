#include "train/plot_axis.h"

#include <fmt/format.h>

#include <cmath>

namespace occ::train {

std::vector<double> linear_ticks(double lo, double hi, int max_ticks) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / std::max(1, max_ticks - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step)
    t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

std::vector<double> log_ticks(double lo, double hi) {
  if (!(lo > 0) || !(hi > lo)) return {lo};
  const int d0 = int(std::floor(std::log10(lo) + 1e-9)), d1 = int(std::ceil(std::log10(hi) - 1e-9));
  // Few decades: 1, 2, 5 in each; many: every decade (or every other past 8).
  const bool fine = d1 - d0 <= 2;
  const int every = d1 - d0 > 8 ? 2 : 1;
  std::vector<double> t;
  for (int d = d0; d <= d1; ++d) {
    if (!fine && (d - d0) % every) continue;
    for (double m : fine ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
      const double v = m * std::pow(10.0, d);
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) t.push_back(v);
    }
  }
  if (t.size() < 2) t = {lo, hi};
  return t;
}

std::string tick_label(double v) {
  if (v == 0) return "0";
  const double a = std::abs(v);
  if (a >= 1e5 || a < 1e-4) return fmt::format("{:.0e}", v);
  return fmt::format("{:g}", v);
}

}  // namespace occ::train

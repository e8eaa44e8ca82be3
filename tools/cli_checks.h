#pragma once
// Flag checks CLI11 lacks: CLI::Range lets NaN through (every comparison with NaN is false),
// so a value such as `--max-flow nan` would be taken; FiniteRange refuses it by name.
#include <CLI/CLI.hpp>
#include <cmath>
#include <string>

namespace occ::tools {

inline CLI::Validator FiniteRange(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        double v = 0;
        size_t used = 0;
        try {
          v = std::stod(s, &used);
        } catch (const std::exception&) {
          return "Value " + s + " is not a number";
        }
        if (used != s.size() || !std::isfinite(v)) return "Value " + s + " is not a finite number";
        if (v < lo || v > hi)
          return "Value " + s + " not in range " + CLI::detail::to_string(lo) + " to " +
                 CLI::detail::to_string(hi);
        return {};
      },
      "FINITE in [" + CLI::detail::to_string(lo) + " - " + CLI::detail::to_string(hi) + "]");
}

}  // namespace occ::tools

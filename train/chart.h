#pragma once
// A line chart as a PNG (OpenCV only): series over steps, dashed reference levels, round
// ticks (train/plot_axis.h), a legend on the right. Shared by a run's own plots
// (train/plot.h) and the comparison of several runs (train/plot_compare.h).
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace occ::train {

struct Series {
  std::string name;
  cv::Scalar colour;                           // BGR
  std::vector<std::pair<double, double>> pts;  // (step, value); non-finite values are gaps
};

// A horizontal reference line across the chart (the zero-flow EPE, a warning level).
struct Level {
  std::string name;
  cv::Scalar colour;
  double value;
};

struct Axis {
  bool log = false;
  double fixed_lo = NAN, fixed_hi = NAN;  // a fixed range (e.g. a fraction 0..1)
};

// Writes nothing when no series has a point to show. Throws std::runtime_error naming the
// file when it cannot be written.
void draw_chart(const std::filesystem::path& path, const std::string& title,
                const std::vector<Series>& series, const std::vector<Level>& levels,
                const Axis& axis, const std::string& y_label);

}  // namespace occ::train

#include "train/chart.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "train/plot_axis.h"

namespace occ::train {
namespace {

// The largest 1 / 2 / 5 x 10^k at most v (down) or the smallest at least v (up).
double round125(double v, bool up) {
  const double mag = std::pow(10.0, std::floor(std::log10(v)));
  if (up) {
    for (double m : {1.0, 2.0, 5.0, 10.0})
      if (m * mag >= v * (1 - 1e-9)) return m * mag;
    return 10 * mag;
  }
  for (double m : {10.0, 5.0, 2.0, 1.0})
    if (m * mag <= v * (1 + 1e-9)) return m * mag;
  return mag;
}

void dashed_line(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& c) {
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  for (double t = 0; t < len; t += 12) {
    const double t1 = std::min(len, t + 7);
    cv::line(img, {a.x + int((b.x - a.x) * t / len), a.y + int((b.y - a.y) * t / len)},
             {a.x + int((b.x - a.x) * t1 / len), a.y + int((b.y - a.y) * t1 / len)}, c, 2,
             cv::LINE_AA);
  }
}

}  // namespace

void draw_chart(const std::filesystem::path& path, const std::string& title,
                const std::vector<Series>& series, const std::vector<Level>& levels,
                const Axis& axis, const std::string& y_label) {
  const int W = 900, H = 500, L = 80, R = 190, T = 40, B = 50;
  const bool log_y = axis.log;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  // A log axis cannot show zeros (e.g. an inpainting loss with no occluded pixel): skip them.
  auto shown = [&](double v) { return std::isfinite(v) && (!log_y || v > 0); };
  for (const auto& s : series)
    for (auto [x, y] : s.pts) {
      if (!shown(y)) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  if (x0 > x1) return;
  for (const Level& l : levels)
    if (shown(l.value)) {
      y0 = std::min(y0, l.value);
      y1 = std::max(y1, l.value);
    }
  if (std::isfinite(axis.fixed_lo)) y0 = axis.fixed_lo, y1 = axis.fixed_hi;
  // Round ends: ticks sit on 1 / 2 / 5 x 10^k values (log) or on multiples of the step.
  std::vector<double> yt;
  if (log_y) {
    y0 = round125(y0, false);
    y1 = round125(y1, true);
    if (y1 <= y0) y1 = round125(y0 * 1.01, true);
    yt = log_ticks(y0, y1);
  } else {
    if (y1 - y0 < 1e-9) y0 -= 0.5, y1 += 0.5;
    yt = linear_ticks(y0, y1);
    const double st = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
    y0 = std::floor(y0 / st + 1e-9) * st;
    y1 = std::ceil(y1 / st - 1e-9) * st;
    yt = linear_ticks(y0, y1);
  }
  if (x1 == x0) x1 = x0 + 1;
  std::vector<double> xt = linear_ticks(x0, x1);
  auto fy = [&](double v) { return log_y ? std::log10(std::max(v, 1e-30)) : v; };
  const double fy0 = fy(y0), fy1 = fy(y1);
  auto px = [&](double x) { return L + int((x - x0) / (x1 - x0) * (W - L - R)); };
  auto py = [&](double y) { return H - B - int((fy(y) - fy0) / (fy1 - fy0) * (H - T - B)); };
  for (double v : yt) {
    const int y = py(v);
    cv::line(img, {L, y}, {W - R, y}, cv::Scalar(225, 225, 225), 1);
    const std::string label = tick_label(v);
    cv::putText(img, label, {L - 8 - 8 * int(label.size()), y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1);
  }
  for (double v : xt) {
    const int x = px(v);
    cv::line(img, {x, H - B}, {x, H - B + 4}, cv::Scalar(0, 0, 0), 1);
    const std::string label = tick_label(v);
    cv::putText(img, label, {x - 4 * int(label.size()), H - B + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1);
  }
  cv::rectangle(img, {L, T}, {W - R, H - B}, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, title, {L, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "step", {(L + W - R) / 2 - 20, H - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(0, 0, 0), 1);
  cv::putText(img, y_label, {5, T - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  int ly = T + 10;
  auto legend = [&](const std::string& name, const cv::Scalar& c, bool dashed) {
    if (dashed)
      dashed_line(img, {W - R + 10, ly}, {W - R + 35, ly}, c);
    else
      cv::line(img, {W - R + 10, ly}, {W - R + 35, ly}, c, 2);
    cv::putText(img, name, {W - R + 40, ly + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1);
    ly += 20;
  };
  for (const Level& l : levels) {
    if (!shown(l.value)) continue;
    dashed_line(img, {L, py(l.value)}, {W - R, py(l.value)}, l.colour);
    legend(l.name, l.colour, true);
  }
  for (const auto& s : series) {
    std::vector<cv::Point> poly;
    for (auto [x, y] : s.pts)
      if (shown(y)) poly.push_back({px(x), py(y)});
    if (poly.empty()) continue;
    if (poly.size() > 1) cv::polylines(img, poly, false, s.colour, 2, cv::LINE_AA);
    if (poly.size() <= 12)
      for (const cv::Point& q : poly) cv::circle(img, q, 3, s.colour, -1, cv::LINE_AA);
    legend(s.name, s.colour, false);
  }
  if (!cv::imwrite(path.string(), img))
    throw std::runtime_error(fmt::format("{}: cannot write the plot", path.string()));
}

}  // namespace occ::train

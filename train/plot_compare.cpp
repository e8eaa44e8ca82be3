#include "train/plot_compare.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "train/chart.h"
#include "train/run_log.h"

namespace occ::train {
namespace {

struct Curve {
  std::map<double, double> by_step;  // a step validated twice (a resumed run): the last
  double zero_epe = NAN;
};

Curve read_curve(const std::filesystem::path& log, const std::string& metric) {
  Curve c;
  for_each_record(log, [&](const nlohmann::json& j) {
    if (j.value("type", "") != "val" || !j.contains("step") || !j["step"].is_number()) return;
    if (j.contains(metric) && j[metric].is_number())
      c.by_step[j["step"].get<double>()] = j[metric].get<double>();
    if (j.contains("zero_epe") && j["zero_epe"].is_number()) c.zero_epe = j["zero_epe"];
  });
  if (c.by_step.empty())
    throw std::runtime_error(
        fmt::format("{}: no validation record with '{}' to plot", log.string(), metric));
  return c;
}

const std::vector<cv::Scalar> kPalette = {{0, 0, 0},     {0, 110, 230}, {200, 80, 0},
                                          {0, 150, 0},   {160, 0, 160}, {0, 0, 200},
                                          {150, 150, 0}, {90, 90, 160}};

}  // namespace

const std::vector<std::string>& validation_metrics() {
  static const std::vector<std::string> m = {"epe", "epe_noc", "epe_occ", "epe_oof", "epe_occ_in"};
  return m;
}

std::vector<ValidationCurve> validation_curves(const std::vector<LabelledRuns>& runs,
                                               const std::string& metric) {
  const auto& ok = validation_metrics();
  if (std::find(ok.begin(), ok.end(), metric) == ok.end())
    throw std::runtime_error(
        fmt::format("unknown validation metric '{}' (one of: {})", metric, fmt::join(ok, ", ")));
  if (runs.empty()) throw std::runtime_error("no run to plot");
  std::vector<ValidationCurve> out;
  for (const LabelledRuns& lr : runs) {
    std::vector<Curve> curves;
    for (const auto& log : lr.logs) curves.push_back(read_curve(log, metric));
    if (curves.empty()) throw std::runtime_error(fmt::format("label '{}' has no run", lr.label));
    ValidationCurve c;
    c.name = lr.logs.size() > 1 ? fmt::format("{} (x{})", lr.label, lr.logs.size()) : lr.label;
    c.zero_epe = curves.front().zero_epe;
    for (auto [step, v] : curves.front().by_step) {
      double sum = v;
      bool everywhere = true;
      for (size_t k = 1; k < curves.size() && everywhere; ++k) {
        auto it = curves[k].by_step.find(step);
        everywhere = it != curves[k].by_step.end();
        if (everywhere) sum += it->second;
      }
      if (everywhere) c.pts.push_back({step, sum / double(curves.size())});
    }
    if (c.pts.empty())
      throw std::runtime_error(
          fmt::format("the {} runs labelled '{}' share no validation step to average",
                      lr.logs.size(), lr.label));
    out.push_back(std::move(c));
  }
  return out;
}

void plot_validation(const std::vector<LabelledRuns>& runs, const std::string& metric,
                     const std::string& title, const std::filesystem::path& out) {
  std::vector<Series> series;
  const std::vector<ValidationCurve> curves = validation_curves(runs, metric);
  for (size_t r = 0; r < curves.size(); ++r)
    series.push_back({curves[r].name, kPalette[r % kPalette.size()], curves[r].pts});
  // The zero-flow level is the set's mean |gt| over all pixels: only beside the EPE of all.
  std::vector<Level> levels;
  if (metric == "epe" && std::isfinite(curves.front().zero_epe))
    levels.push_back({"zero-flow EPE", {150, 150, 150}, curves.front().zero_epe});
  draw_chart(out, title, series, levels, Axis{}, fmt::format("{} (px)", metric));
}

}  // namespace occ::train

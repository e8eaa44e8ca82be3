#include "train/plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace occ::train {
namespace {

struct Series {
  std::string name;
  cv::Scalar colour;
  std::vector<std::pair<double, double>> pts;
};

void draw_chart(const std::filesystem::path& path, const std::string& title,
                const std::vector<Series>& series, bool log_y) {
  const int W = 900, H = 500, L = 80, R = 170, T = 40, B = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  auto fy = [&](double v) { return log_y ? std::log10(std::max(v, 1e-12)) : v; };
  // A log axis cannot show zeros (e.g. an inpainting loss with no occluded pixel): skip them.
  auto shown = [&](double v) { return std::isfinite(v) && (!log_y || v > 0); };
  for (const auto& s : series)
    for (auto [x, y] : s.pts) {
      if (!shown(y)) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, fy(y));
      y1 = std::max(y1, fy(y));
    }
  if (x0 > x1) return;
  if (x1 == x0) x1 = x0 + 1;
  if (y1 - y0 < 1e-9) {
    y0 -= 0.5;
    y1 += 0.5;
  }
  double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  auto px = [&](double x) { return L + int((x - x0) / (x1 - x0) * (W - L - R)); };
  auto py = [&](double y) { return H - B - int((fy(y) - y0) / (y1 - y0) * (H - T - B)); };
  cv::rectangle(img, {L, T}, {W - R, H - B}, cv::Scalar(0, 0, 0), 1);
  for (int k = 0; k <= 4; ++k) {
    double v = y0 + (y1 - y0) * k / 4;
    int y = H - B - int(double(k) / 4 * (H - T - B));
    cv::line(img, {L, y}, {W - R, y}, cv::Scalar(225, 225, 225), 1);
    std::string label = log_y ? fmt::format("{:.3g}", std::pow(10.0, v)) : fmt::format("{:.3g}", v);
    cv::putText(img, label, {5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
  }
  for (int k = 0; k <= 4; ++k) {
    double v = x0 + (x1 - x0) * k / 4;
    cv::putText(img, fmt::format("{:.0f}", v), {px(v) - 10, H - B + 18}, cv::FONT_HERSHEY_SIMPLEX,
                0.4, cv::Scalar(0, 0, 0), 1);
  }
  cv::putText(img, title, {L, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "step", {W / 2 - 20, H - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0),
              1);
  int ly = T + 10;
  for (const auto& s : series) {
    std::vector<cv::Point> poly;
    for (auto [x, y] : s.pts)
      if (shown(y)) poly.push_back({px(x), py(y)});
    if (poly.size() == 1) cv::circle(img, poly[0], 3, s.colour, -1);
    if (poly.size() > 1) cv::polylines(img, poly, false, s.colour, 2, cv::LINE_AA);
    cv::line(img, {W - R + 10, ly}, {W - R + 35, ly}, s.colour, 2);
    cv::putText(img, s.name, {W - R + 40, ly + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1);
    ly += 20;
  }
  if (!cv::imwrite(path.string(), img))
    throw std::runtime_error(fmt::format("{}: cannot write the plot", path.string()));
}

}  // namespace

std::vector<std::filesystem::path> plot_log(const std::filesystem::path& log,
                                            const std::filesystem::path& prefix) {
  std::ifstream f(log);
  if (!f) throw std::runtime_error(fmt::format("{}: cannot open the training log", log.string()));
  std::vector<Series> loss = {{"total", {0, 0, 0}, {}},
                              {"photo", {200, 80, 0}, {}},
                              {"census x l", {0, 150, 0}, {}},
                              {"inpaint", {0, 0, 200}, {}},
                              {"smooth x l", {160, 0, 160}, {}}};
  std::vector<Series> val = {{"EPE all", {0, 0, 0}, {}},
                             {"EPE noc", {200, 80, 0}, {}},
                             {"EPE occ", {0, 0, 200}, {}},
                             {"zero-flow EPE", {150, 150, 150}, {}}};
  std::string line;
  int lineno = 0, train_records = 0;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const std::exception&) {
      throw std::runtime_error(fmt::format("{}:{}: not a JSON line", log.string(), lineno));
    }
    std::string type = j.value("type", "");
    double step = j.value("step", 0.0);
    auto num = [&](const char* k) {
      return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan("");
    };
    if (type == "train") {
      ++train_records;
      loss[0].pts.push_back({step, num("loss")});
      loss[1].pts.push_back({step, num("photo")});
      loss[2].pts.push_back({step, num("census_weighted")});
      loss[3].pts.push_back({step, num("inpaint")});
      loss[4].pts.push_back({step, num("smooth_weighted")});
    } else if (type == "val") {
      val[0].pts.push_back({step, num("epe")});
      val[1].pts.push_back({step, num("epe_noc")});
      val[2].pts.push_back({step, num("epe_occ")});
      val[3].pts.push_back({step, num("zero_epe")});
    }
  }
  if (!train_records)
    throw std::runtime_error(fmt::format("{}: no training records to plot", log.string()));
  std::vector<std::filesystem::path> out;
  std::filesystem::path lp = prefix.string() + "_loss.png";
  draw_chart(lp, "training loss terms (log scale)", loss, true);
  out.push_back(lp);
  if (!val[0].pts.empty()) {
    std::filesystem::path vp = prefix.string() + "_val.png";
    draw_chart(vp, "validation end-point error (px)", val, false);
    out.push_back(vp);
  }
  return out;
}

}  // namespace occ::train

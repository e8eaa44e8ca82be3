#include "viz/render.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "viz/flow_color.h"

namespace occ::viz {
namespace {

std::string lower_ext(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(),
                 [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

// Colours a batch of one: flow (2 planes) and a 0/1 mask through the shader.
cv::Mat colour_planes(Context& ctx, int w, int h, const std::vector<float>& flow,
                      const std::vector<float>& valid, float max_flow) {
  Arena arena(ctx, MemoryKind::Device, "render");
  Tensor tf = arena.tensor({1, 2, h, w}), tm = arena.tensor({1, 1, h, w});
  Tensor ty = arena.tensor({1, 3, h, w});
  upload(ctx, tf, flow);
  upload(ctx, tm, valid);
  Recorder rec(ctx);
  flow_color(rec, tf, tm, ty, max_flow);
  rec.run();
  std::vector<float> rgb = download(ctx, ty);
  cv::Mat out(h, w, CV_8UC3);
  const size_t hw = size_t(w) * h;
  for (int y = 0; y < h; ++y) {
    auto* row = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < w; ++x) {
      size_t i = size_t(y) * w + x;
      row[x] = cv::Vec3b(uint8_t(rgb[2 * hw + i]), uint8_t(rgb[hw + i]), uint8_t(rgb[i]));
    }
  }
  return out;
}

}  // namespace

data::FlowField read_flow_file(const std::filesystem::path& path) {
  std::string e = lower_ext(path);
  if (e == ".flo") return data::read_flo(path);
  if (e == ".png") return data::read_kitti_flow(path);
  throw data::DataError(fmt::format(
      "{}: unknown flow format '{}' (expected .flo or a KITTI 16-bit .png)", path.string(), e));
}

float auto_max_flow(const data::FlowField& f, bool robust, double percentile) {
  std::vector<double> mag;
  const size_t hw = size_t(f.w) * f.h;
  mag.reserve(hw);
  for (size_t i = 0; i < hw; ++i) {
    float u = f.u()[i], v = f.v()[i];
    if (!f.valid[i] || !(std::fabs(u) <= 1e9f) || !(std::fabs(v) <= 1e9f)) continue;
    mag.push_back(std::hypot(double(u), double(v)));
  }
  double m = 0;
  if (!mag.empty()) {
    if (robust) {
      double p = std::clamp(percentile, 0.0, 100.0);
      size_t k = size_t(std::floor(p / 100.0 * double(mag.size() - 1)));
      std::nth_element(mag.begin(), mag.begin() + k, mag.end());
      m = mag[k];
    } else {
      m = *std::max_element(mag.begin(), mag.end());
    }
  }
  if (!(m > 0)) return 1.0f;
  return float(std::clamp(m * (1.0 + 1e-4), double(kMinMaxFlow), double(kMaxMaxFlow)));
}

cv::Mat colorize(Context& ctx, const data::FlowField& f, float max_flow) {
  if (f.w <= 0 || f.h <= 0) throw std::invalid_argument("colorize: empty flow field");
  std::vector<float> valid(f.valid.begin(), f.valid.end());
  return colour_planes(ctx, f.w, f.h, f.data, valid, max_flow);
}

void add_legend(Context& ctx, cv::Mat& img, float max_flow) {
  int size = std::max(24, std::min(img.cols, img.rows) / 5);
  if (size > img.cols || size > img.rows) return;  // too small an image for an inset
  const double r = 0.5 * (size - 1);
  std::vector<float> flow(size_t(2) * size * size), valid(size_t(size) * size);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      size_t i = size_t(y) * size + x;
      double dx = (x - r) / r, dy = (y - r) / r;
      flow[i] = float(dx * max_flow * 0.999);  // the rim just inside max_flow: not dimmed
      flow[size_t(size) * size + i] = float(dy * max_flow * 0.999);
      valid[i] = dx * dx + dy * dy <= 1.0 ? 1.0f : 0.0f;
    }
  cv::Mat disc = colour_planes(ctx, size, size, flow, valid, max_flow);
  int margin = std::max(2, size / 12);
  int x0 = std::max(0, img.cols - size - margin), y0 = std::max(0, img.rows - size - margin);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      if (valid[size_t(y) * size + x] != 0)
        img.at<cv::Vec3b>(y0 + y, x0 + x) = disc.at<cv::Vec3b>(y, x);
  cv::circle(img, cv::Point(x0 + int(r + 0.5), y0 + int(r + 0.5)), int(r + 0.5),
             cv::Scalar(128, 128, 128), 1, cv::LINE_AA);
}

std::array<uint8_t, 3> epe_colour(double e) {
  static const uint8_t lut[10][3] = {
      {49, 54, 149},   {69, 117, 180}, {116, 173, 209}, {171, 217, 233}, {224, 243, 248},
      {254, 224, 144}, {253, 174, 97}, {244, 109, 67},  {215, 48, 39},   {165, 0, 38}};
  int bin = 0;
  double t = 0.1875;
  while (bin < 9 && !(e < t)) {  // NaN lands in the last bin
    ++bin;
    t *= 2;
  }
  return {lut[bin][0], lut[bin][1], lut[bin][2]};
}

cv::Mat epe_map(const data::FlowField& est, const data::FlowField& gt) {
  if (est.w != gt.w || est.h != gt.h)
    throw std::invalid_argument(fmt::format("error map: flow {}x{} and ground truth {}x{} differ",
                                            est.w, est.h, gt.w, gt.h));
  cv::Mat out(gt.h, gt.w, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < gt.h; ++y)
    for (int x = 0; x < gt.w; ++x) {
      size_t i = size_t(y) * gt.w + x;
      if (!gt.valid[i]) continue;
      double du = double(est.u()[i]) - gt.u()[i], dv = double(est.v()[i]) - gt.v()[i];
      auto c = epe_colour(std::sqrt(du * du + dv * dv));
      out.at<cv::Vec3b>(y, x) = cv::Vec3b(c[2], c[1], c[0]);
    }
  return out;
}

void draw_arrows(cv::Mat& img, const data::FlowField& f, int step) {
  if (step <= 0) throw std::invalid_argument("arrows: the step must be positive");
  if (img.cols != f.w || img.rows != f.h)
    throw std::invalid_argument("arrows: image and flow differ in size");
  for (int pass = 0; pass < 2; ++pass)  // white halo first, then the black arrows on top
    for (int y = step / 2; y < f.h; y += step)
      for (int x = step / 2; x < f.w; x += step) {
        size_t i = size_t(y) * f.w + x;
        float u = f.u()[i], v = f.v()[i];
        if (!f.valid[i] || !(std::fabs(u) <= 1e4f) || !(std::fabs(v) <= 1e4f)) continue;
        cv::Point2d a(x, y), b(x + u, y + v);
        double len = std::hypot(u, v);
        double tip = len > 0 ? std::min(0.35, 4.0 / len) : 0.0;
        cv::Scalar c = pass == 0 ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0);
        cv::arrowedLine(img, cv::Point(cvRound(a.x), cvRound(a.y)),
                        cv::Point(cvRound(b.x), cvRound(b.y)), c, pass == 0 ? 3 : 1, cv::LINE_AA, 0,
                        tip);
      }
}

cv::Mat image_bgr(const data::Image& img) {
  return data::image_to_bgr8(img);
}

cv::Mat mask_bgr(const data::Mask& m) {
  cv::Mat out(m.h, m.w, CV_8UC3);
  for (int y = 0; y < m.h; ++y)
    for (int x = 0; x < m.w; ++x) {
      uint8_t g = m.at(y, x) ? 255 : 0;
      out.at<cv::Vec3b>(y, x) = cv::Vec3b(g, g, g);
    }
  return out;
}

cv::Mat panel(const std::vector<std::pair<std::string, cv::Mat>>& tiles) {
  if (tiles.empty()) throw std::invalid_argument("panel: no tiles");
  const int w = tiles[0].second.cols, h = tiles[0].second.rows, gap = 4;
  for (const auto& [name, t] : tiles)
    if (t.cols != w || t.rows != h || t.type() != CV_8UC3)
      throw std::invalid_argument(
          fmt::format("panel: tile '{}' is {}x{}, the first is {}x{}", name, t.cols, t.rows, w, h));
  int n = int(tiles.size());
  cv::Mat out(h, n * w + (n - 1) * gap, CV_8UC3, cv::Scalar(255, 255, 255));
  double scale = std::clamp(h / 400.0, 0.4, 1.5);
  for (int k = 0; k < n; ++k) {
    cv::Mat roi = out(cv::Rect(k * (w + gap), 0, w, h));
    tiles[k].second.copyTo(roi);
    cv::Point org(6, int(6 + 22 * scale));
    cv::putText(roi, tiles[k].first, org, cv::FONT_HERSHEY_SIMPLEX, 0.7 * scale,
                cv::Scalar(0, 0, 0), 4, cv::LINE_AA);
    cv::putText(roi, tiles[k].first, org, cv::FONT_HERSHEY_SIMPLEX, 0.7 * scale,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  return out;
}

void write_bgr(const std::filesystem::path& path, const cv::Mat& img) {
  data::write_mat(path, img, "image");
}

}  // namespace occ::viz

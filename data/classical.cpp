#include "data/classical.h"

#include <fmt/format.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>

#include "data/image_io.h"

#ifdef OCCFLOW_HAVE_OPTFLOW
#include <opencv2/optflow.hpp>
#endif

namespace occ::data {
namespace {

cv::Mat grey8(const Image& img) {
  cv::Mat bgr = image_to_bgr8(img), g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

FlowField from_mat(const cv::Mat& flow) {
  if (flow.type() != CV_32FC2)
    throw std::runtime_error("classical flow: OpenCV returned a non-CV_32FC2 field");
  FlowField f(flow.cols, flow.rows);
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* row = flow.ptr<cv::Vec2f>(y);
    for (int x = 0; x < flow.cols; ++x) {
      size_t i = size_t(y) * flow.cols + x;
      f.u()[i] = row[x][0];
      f.v()[i] = row[x][1];
    }
  }
  return f;
}

std::string canonical(const std::string& name) {
  return name == "dis" ? "dis-medium" : name;
}

}  // namespace

std::vector<std::string> classical_methods() {
  return {"dis", "dis-ultrafast", "dis-fast", "dis-medium", "farneback", "deepflow", "tvl1"};
}

bool is_classical_method(const std::string& name) {
  auto m = classical_methods();
  return std::find(m.begin(), m.end(), name) != m.end();
}

bool classical_method_available(const std::string& name) {
  return is_classical_method(name) && classical_unavailable_reason(name).empty();
}

std::string classical_unavailable_reason(const std::string& name) {
  if (!is_classical_method(name)) return fmt::format("'{}' is not a classical method", name);
#ifndef OCCFLOW_HAVE_OPTFLOW
  if (name == "deepflow" || name == "tvl1")
    return fmt::format(
        "method '{}' is unavailable: this build has no OpenCV optflow module (opencv-contrib; "
        "e.g. libopencv-contrib-dev), reconfigure after installing it",
        name);
#endif
  return "";
}

FlowField classical_flow(const std::string& method, const Image& img1, const Image& img2) {
  if (!is_classical_method(method))
    throw std::invalid_argument(fmt::format("unknown classical method '{}'", method));
  if (std::string why = classical_unavailable_reason(method); !why.empty())
    throw std::invalid_argument(why);
  if (img1.w != img2.w || img1.h != img2.h || img1.empty())
    throw std::invalid_argument(
        fmt::format("classical flow: frames are {}x{} and {}x{}", img1.w, img1.h, img2.w, img2.h));
  const std::string m = canonical(method);
  cv::Mat a = grey8(img1), b = grey8(img2), flow;
  if (m.rfind("dis-", 0) == 0) {
    int preset = m == "dis-ultrafast" ? cv::DISOpticalFlow::PRESET_ULTRAFAST
                 : m == "dis-fast"    ? cv::DISOpticalFlow::PRESET_FAST
                                      : cv::DISOpticalFlow::PRESET_MEDIUM;
    cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(preset);
    dis->calc(a, b, flow);
  } else if (m == "farneback") {
    // A 5-level pyramid of scale 0.5 (motions up to ~100 px), 15 px averaging window,
    // 3 iterations per level, degree-5 polynomial expansion with sigma 1.1 (the value
    // OpenCV's documentation recommends for poly_n = 5), box window (flags 0).
    cv::calcOpticalFlowFarneback(a, b, flow, 0.5, 5, 15, 3, 5, 1.1, 0);
  } else {
#ifdef OCCFLOW_HAVE_OPTFLOW
    if (m == "deepflow") {
      cv::Ptr<cv::DenseOpticalFlow> df = cv::optflow::createOptFlow_DeepFlow();
      df->calc(a, b, flow);
    } else {
      cv::Ptr<cv::optflow::DualTVL1OpticalFlow> tv = cv::optflow::DualTVL1OpticalFlow::create();
      tv->calc(a, b, flow);
    }
#endif
  }
  return from_mat(flow);
}

}  // namespace occ::data

#include "data/kitti_png.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "data/image_io.h"

namespace occ::data {

FlowField decode_kitti_flow(const uint8_t* bytes, size_t n, const std::string& name,
                            const DecodeLimits& lim) {
  cv::Mat m = decode_mat(bytes, n, name, cv::IMREAD_UNCHANGED, lim);
  if (m.depth() != CV_16U || m.channels() != 3)
    throw DataError(
        fmt::format("{}: not a KITTI flow PNG (need 16-bit 3-channel, got {}-bit {}-channel)", name,
                    m.depth() == CV_16U ? 16 : 8, m.channels()));
  FlowField f(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    const uint16_t* row = m.ptr<uint16_t>(y);
    for (int x = 0; x < m.cols; ++x) {
      size_t i = size_t(y) * m.cols + x;
      bool ok = row[3 * x + 0] != 0;
      f.valid[i] = ok ? 1 : 0;
      f.u()[i] = ok ? (float(row[3 * x + 2]) - 32768.f) / 64.f : 0.f;
      f.v()[i] = ok ? (float(row[3 * x + 1]) - 32768.f) / 64.f : 0.f;
    }
  }
  return f;
}

FlowField read_kitti_flow(const std::filesystem::path& path) {
  auto bytes = read_bytes(path);
  return decode_kitti_flow(bytes.data(), bytes.size(), path.string());
}

void write_kitti_flow(const std::filesystem::path& path, const FlowField& f) {
  if (f.w <= 0 || f.h <= 0 || f.data.size() != size_t(2) * f.w * f.h)
    throw DataError(fmt::format("{}: malformed flow field {} x {}", path.string(), f.w, f.h));
  const bool has_valid = f.valid.size() == size_t(f.w) * f.h;
  cv::Mat m(f.h, f.w, CV_16UC3);
  auto enc = [](float v) {
    return uint16_t(std::clamp(std::lround(double(v) * 64.0 + 32768.0), 0L, 65535L));
  };
  for (int y = 0; y < f.h; ++y) {
    uint16_t* row = m.ptr<uint16_t>(y);
    for (int x = 0; x < f.w; ++x) {
      size_t i = size_t(y) * f.w + x;
      // A NaN, Inf or out-of-range vector (KITTI stores [-512, 512) px) cannot be written as
      // a flow: it is written invalid, never clamped into a valid-looking one.
      const float u = f.u()[i], v = f.v()[i];
      bool ok = (!has_valid || f.valid[i]) && std::fabs(u) < 512.0f && std::fabs(v) < 512.0f;
      row[3 * x + 0] = ok ? 1 : 0;
      row[3 * x + 1] = ok ? enc(v) : 0;
      row[3 * x + 2] = ok ? enc(u) : 0;
    }
  }
  write_mat(path, m, "KITTI flow PNG");
}

}  // namespace occ::data

#include "data/image_io.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "data/io_util.h"

namespace occ::data {
namespace {

uint32_t be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3];
}
uint32_t be16(const uint8_t* p) {
  return (uint32_t(p[0]) << 8) | p[1];
}
int64_t le32s(const uint8_t* p) {
  return int32_t(uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) |
                 (uint32_t(p[3]) << 24));
}

// PNM header: magic, then width, height (and maxval) as decimal tokens, '#' comments.
bool pnm_size(const uint8_t* b, size_t n, int64_t& w, int64_t& h) {
  size_t i = 2;
  int64_t vals[2];
  for (int k = 0; k < 2; ++k) {
    for (;;) {
      while (i < n && std::isspace(b[i])) ++i;
      if (i < n && b[i] == '#') {
        while (i < n && b[i] != '\n' && b[i] != '\r') ++i;
        continue;
      }
      break;
    }
    if (i >= n || !std::isdigit(b[i])) return false;
    int64_t v = 0;
    while (i < n && std::isdigit(b[i])) {
      v = v * 10 + (b[i++] - '0');
      if (v > (int64_t(1) << 40)) return false;
    }
    vals[k] = v;
  }
  w = vals[0];
  h = vals[1];
  return true;
}

// JPEG: walk the marker segments up to the first start-of-frame.
bool jpeg_size(const uint8_t* b, size_t n, int64_t& w, int64_t& h) {
  size_t i = 2;
  while (i + 4 <= n) {
    if (b[i] != 0xFF) return false;
    while (i < n && b[i] == 0xFF) ++i;
    if (i >= n) return false;
    uint8_t m = b[i++];
    if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;
    if (m == 0xD9 || m == 0xDA || i + 2 > n) return false;  // image data before any frame
    uint32_t len = be16(b + i);
    if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
      if (i + 7 > n) return false;
      h = be16(b + i + 3);
      w = be16(b + i + 5);
      return true;
    }
    if (len < 2) return false;
    i += len;
  }
  return false;
}

// The image size from the header, without decoding; throws on unsupported formats.
void sniff_size(const uint8_t* b, size_t n, const std::string& name, int64_t& w, int64_t& h) {
  static const uint8_t png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (n >= 8 && std::equal(png_sig, png_sig + 8, b)) {
    if (n < 24 || std::string(reinterpret_cast<const char*>(b + 12), 4) != "IHDR")
      throw DataError(fmt::format("{}: truncated or corrupt PNG header (no IHDR)", name));
    w = be32(b + 16);
    h = be32(b + 20);
    return;
  }
  if (n >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') {
    if (!pnm_size(b, n, w, h)) throw DataError(fmt::format("{}: corrupt PNM header", name));
    return;
  }
  if (n >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) {
    if (!jpeg_size(b, n, w, h))
      throw DataError(fmt::format("{}: corrupt or truncated JPEG (no frame header)", name));
    return;
  }
  if (n >= 2 && b[0] == 'B' && b[1] == 'M') {
    if (n < 26) throw DataError(fmt::format("{}: truncated BMP header", name));
    if (le32s(b + 14) == 12) {  // OS/2 core header: 16-bit sizes
      w = b[18] | (b[19] << 8);
      h = b[20] | (b[21] << 8);
    } else {
      w = le32s(b + 18);
      h = std::abs(le32s(b + 22));  // negative height = top-down rows
    }
    return;
  }
  if (n == 0) throw DataError(fmt::format("{}: empty file", name));
  throw DataError(fmt::format("{}: not a supported image (PNG, PPM/PGM, JPEG, BMP)", name));
}

}  // namespace

cv::Mat decode_mat(const uint8_t* bytes, size_t n, const std::string& name, int flags,
                   const DecodeLimits& lim) {
  int64_t w = 0, h = 0;
  sniff_size(bytes, n, name, w, h);
  check_size(w, h, name, lim);
  cv::Mat out;
  try {
    cv::Mat buf(1, int(n), CV_8U, const_cast<uint8_t*>(bytes));
    out = cv::imdecode(buf, flags);
  } catch (const cv::Exception& e) {
    throw DataError(fmt::format("{}: cannot decode image ({})", name, e.what()));
  }
  if (out.empty())
    throw DataError(fmt::format("{}: cannot decode image (corrupt or truncated)", name));
  if (out.cols != w || out.rows != h)
    throw DataError(fmt::format("{}: decoded size {} x {} differs from the header's {} x {}", name,
                                out.cols, out.rows, w, h));
  return out;
}

Image image_from_bgr8(const cv::Mat& bgr) {
  Image img(bgr.cols, bgr.rows);
  const float s = 1.f / 255.f;
  float* r = img.plane(0);
  float* g = img.plane(1);
  float* b = img.plane(2);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* row = bgr.ptr<uint8_t>(y);
    size_t o = size_t(y) * bgr.cols;
    for (int x = 0; x < bgr.cols; ++x) {
      b[o + x] = row[3 * x + 0] * s;
      g[o + x] = row[3 * x + 1] * s;
      r[o + x] = row[3 * x + 2] * s;
    }
  }
  return img;
}

cv::Mat image_to_bgr8(const Image& img) {
  cv::Mat m(img.h, img.w, CV_8UC3);
  auto q = [](float v) { return uint8_t(std::lround(std::clamp(v, 0.f, 1.f) * 255.f)); };
  for (int y = 0; y < img.h; ++y) {
    uint8_t* row = m.ptr<uint8_t>(y);
    for (int x = 0; x < img.w; ++x) {
      row[3 * x + 0] = q(img.at(2, y, x));
      row[3 * x + 1] = q(img.at(1, y, x));
      row[3 * x + 2] = q(img.at(0, y, x));
    }
  }
  return m;
}

Image decode_image(const uint8_t* bytes, size_t n, const std::string& name,
                   const DecodeLimits& lim) {
  // IGNORE_ORIENTATION: an EXIF rotation would make the frame disagree with its flow.
  cv::Mat m = decode_mat(bytes, n, name, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION, lim);
  if (m.type() != CV_8UC3) throw DataError(fmt::format("{}: unexpected pixel type", name));
  return image_from_bgr8(m);
}

Image read_image(const std::filesystem::path& path) {
  auto bytes = read_bytes(path);
  return decode_image(bytes.data(), bytes.size(), path.string());
}

void write_mat(const std::filesystem::path& path, const cv::Mat& m, const std::string& what) {
  std::vector<uint8_t> buf;
  bool ok = false;
  try {
    ok = cv::imencode(path.extension().string(), m, buf);
  } catch (const cv::Exception& e) {
    throw DataError(fmt::format("{}: cannot encode the {} ({})", path.string(), what, e.what()));
  }
  if (!ok)
    throw DataError(fmt::format("{}: cannot encode the {} as '{}'", path.string(), what,
                                path.extension().string()));
  write_bytes(path, buf.data(), buf.size());
}

void write_image(const std::filesystem::path& path, const Image& img) {
  if (img.empty())
    throw DataError(fmt::format("{}: refusing to write an empty image", path.string()));
  write_mat(path, image_to_bgr8(img), "image");
}

Mask decode_mask(const uint8_t* bytes, size_t n, const std::string& name, const DecodeLimits& lim) {
  cv::Mat m = decode_mat(bytes, n, name, cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION, lim);
  if (m.type() != CV_8UC1) throw DataError(fmt::format("{}: unexpected mask pixel type", name));
  Mask out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    const uint8_t* row = m.ptr<uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) out.at(y, x) = row[x] ? 1 : 0;
  }
  return out;
}

Mask read_mask(const std::filesystem::path& path) {
  auto bytes = read_bytes(path);
  return decode_mask(bytes.data(), bytes.size(), path.string());
}

void write_mask(const std::filesystem::path& path, const Mask& m) {
  if (m.w <= 0 || m.h <= 0)
    throw DataError(fmt::format("{}: refusing to write an empty mask", path.string()));
  cv::Mat out(m.h, m.w, CV_8UC1);
  for (int y = 0; y < m.h; ++y)
    for (int x = 0; x < m.w; ++x) out.at<uint8_t>(y, x) = m.at(y, x) ? 255 : 0;
  write_mat(path, out, "mask");
}

}  // namespace occ::data

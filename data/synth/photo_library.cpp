#include "data/synth/photo_library.h"

#include <fmt/format.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "data/io_util.h"
#include "data/sha256.h"
#include "data/synth/photo_exclusions.h"
#include "data/types.h"

namespace occ::data::synth {
namespace fs = std::filesystem;

namespace {

bool is_image(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ".jpg" || e == ".jpeg" || e == ".png" || e == ".ppm" || e == ".bmp";
}

Photo decode(const fs::path& path, const std::vector<uint8_t>& bytes, int max_side) {
  cv::Mat raw(1, int(bytes.size()), CV_8U, const_cast<uint8_t*>(bytes.data()));
  cv::Mat img = cv::imdecode(raw, cv::IMREAD_COLOR);
  if (img.empty()) throw DataError(fmt::format("{}: not a decodable image", path.string()));
  const int side = std::max(img.cols, img.rows);
  if (side > max_side) {
    const double f = double(max_side) / side;
    cv::Mat small;
    cv::resize(img, small,
               cv::Size(std::max(1, int(img.cols * f + 0.5)), std::max(1, int(img.rows * f + 0.5))),
               0, 0, cv::INTER_AREA);
    img = small;
  }
  cv::cvtColor(img, img, cv::COLOR_BGR2RGB);
  Photo p;
  p.w = img.cols;
  p.h = img.rows;
  p.rgb.resize(size_t(p.w) * p.h * 3);
  for (int y = 0; y < p.h; ++y)
    std::copy_n(img.ptr<uint8_t>(y), size_t(p.w) * 3, p.rgb.data() + size_t(y) * p.w * 3);
  return p;
}

}  // namespace

PhotoLibrary load_photo_library(const fs::path& dir, int max_side) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw DataError(fmt::format("{}: photo folder not found (scripts/fetch_photos.sh fetches one)",
                                dir.string()));
  std::vector<std::string> rel;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
       it.increment(ec))
    if (it->is_regular_file() && is_image(it->path()))
      rel.push_back(fs::relative(it->path(), dir).generic_string());
  if (ec) throw DataError(fmt::format("{}: cannot list ({})", dir.string(), ec.message()));
  std::sort(rel.begin(), rel.end());
  PhotoLibrary lib;
  std::string identity;
  for (const std::string& name : rel) {
    const fs::path path = dir / name;
    const std::vector<uint8_t> bytes = read_bytes(path);
    const std::string sha = sha256_hex(bytes.data(), bytes.size());
    if (const ExcludedImage* e = find_excluded(sha)) {
      lib.refused.push_back(fmt::format("{}: evaluation material ({})", name, e->what));
      continue;
    }
    lib.photos.push_back(decode(path, bytes, max_side));
    lib.names.push_back(name);
    lib.sha256.push_back(sha);
    identity += name + " " + sha + "\n";
  }
  if (lib.photos.empty())
    throw DataError(fmt::format("{}: no usable photo (.jpg, .png, .ppm, .bmp){}", dir.string(),
                                lib.refused.empty() ? "" : ", every one is evaluation material"));
  lib.digest = sha256_hex(reinterpret_cast<const uint8_t*>(identity.data()), identity.size());
  return lib;
}

}  // namespace occ::data::synth

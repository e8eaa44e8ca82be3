#pragma once
// Images (PNG, PPM/PGM, JPEG, BMP) through OpenCV as RGB float [0, 1], and 0/1 masks.
// Headers are checked before decoding so a corrupt file cannot trigger a huge allocation.
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "data/io_util.h"
#include "data/types.h"

namespace occ::data {

Image read_image(const std::filesystem::path& path);
Image decode_image(const uint8_t* bytes, size_t n, const std::string& name,
                   const DecodeLimits& lim = {});
// 8-bit output; the format follows the extension (.png, .ppm, .jpg, ...).
void write_image(const std::filesystem::path& path, const Image& img);
// Encodes by the path's extension (.png, .jpg, .ppm...) and writes atomically
// (write_bytes); throws DataError naming the path and `what`.
void write_mat(const std::filesystem::path& path, const cv::Mat& m, const std::string& what);

// Any non-zero grey value counts as 1 (Sintel and KITTI-style masks store 0/255).
Mask read_mask(const std::filesystem::path& path);
Mask decode_mask(const uint8_t* bytes, size_t n, const std::string& name,
                 const DecodeLimits& lim = {});
void write_mask(const std::filesystem::path& path, const Mask& m);  // 0 / 255 PNG

// The checked decode underneath (cv::IMREAD_* flags); used by the KITTI reader too.
cv::Mat decode_mat(const uint8_t* bytes, size_t n, const std::string& name, int flags,
                   const DecodeLimits& lim = {});

// BGR 8-bit <-> planar RGB float.
Image image_from_bgr8(const cv::Mat& bgr);
cv::Mat image_to_bgr8(const Image& img);

}  // namespace occ::data

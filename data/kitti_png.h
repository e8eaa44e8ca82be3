#pragma once
// KITTI flow PNG (SPEC §8): 16-bit RGB, R = u*64 + 2^15, G = v*64 + 2^15, B = valid (0/1).
// OpenCV hands the channels over as B, G, R, so index 2 is u and index 0 the valid flag.
#include <cstdint>
#include <filesystem>
#include <string>

#include "data/io_util.h"
#include "data/types.h"

namespace occ::data {

FlowField read_kitti_flow(const std::filesystem::path& path);
FlowField decode_kitti_flow(const uint8_t* bytes, size_t n, const std::string& name,
                            const DecodeLimits& lim = {});
// Values are rounded to 1/64 px. A pixel that is invalid, NaN or Inf, or outside the
// format's range (|u|, |v| < 512 px) is written invalid (first channel 0), never clamped.
void write_kitti_flow(const std::filesystem::path& path, const FlowField& flow);

}  // namespace occ::data

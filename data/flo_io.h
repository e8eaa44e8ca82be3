#pragma once
// Middlebury .flo (SPEC §8): float 202021.25, int32 w, int32 h, then h x w x (u, v) float32,
// little-endian. |u| or |v| > 1e9 (or a NaN) means unknown: such pixels get valid = 0, flow 0.
#include <cstdint>
#include <filesystem>
#include <string>

#include "data/io_util.h"
#include "data/types.h"

namespace occ::data {

inline constexpr float kFloMagic = 202021.25f;
inline constexpr float kFloUnknown = 1e10f;  // what write_flo stores for invalid pixels

FlowField read_flo(const std::filesystem::path& path);
FlowField decode_flo(const uint8_t* bytes, size_t n, const std::string& name,
                     const DecodeLimits& lim = {});
void write_flo(const std::filesystem::path& path, const FlowField& flow);
std::vector<uint8_t> encode_flo(const FlowField& flow);

}  // namespace occ::data

#include "data/io_util.h"

#include <fmt/format.h>

#include <fstream>

#include "data/types.h"

namespace occ::data {

std::vector<uint8_t> read_bytes(const std::filesystem::path& path) {
  // A directory opens fine as an ifstream on Linux and reports an absurd size.
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw DataError(fmt::format("{}: not a regular file", path.string()));
  std::ifstream f(path, std::ios::binary);
  if (!f) throw DataError(fmt::format("{}: cannot open file", path.string()));
  f.seekg(0, std::ios::end);
  std::streamoff n = f.tellg();
  if (n < 0) throw DataError(fmt::format("{}: cannot read file", path.string()));
  if (n > (std::streamoff(1) << 34))
    throw DataError(fmt::format("{}: file of {} bytes is beyond the 16 GiB cap", path.string(), n));
  f.seekg(0, std::ios::beg);
  std::vector<uint8_t> buf(static_cast<size_t>(n));
  if (n > 0 && !f.read(reinterpret_cast<char*>(buf.data()), n))
    throw DataError(fmt::format("{}: read error", path.string()));
  return buf;
}

void write_bytes(const std::filesystem::path& path, const void* data, size_t n) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw DataError(fmt::format("{}: cannot create file", path.string()));
  f.write(static_cast<const char*>(data), std::streamsize(n));
  if (!f) throw DataError(fmt::format("{}: write error", path.string()));
}

void check_size(int64_t w, int64_t h, const std::string& what, const DecodeLimits& lim) {
  if (w <= 0 || h <= 0)
    throw DataError(fmt::format("{}: invalid size {} x {} (must be positive)", what, w, h));
  if (w > lim.max_side || h > lim.max_side)
    throw DataError(fmt::format("{}: size {} x {} exceeds the cap of {} pixels per side", what, w,
                                h, lim.max_side));
  if (w * h > lim.max_pixels)
    throw DataError(
        fmt::format("{}: size {} x {} exceeds the cap of {} pixels", what, w, h, lim.max_pixels));
}

}  // namespace occ::data

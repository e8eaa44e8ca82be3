#pragma once
// Shared bits of the file readers: whole-file reads and the size caps every parser applies
// before it allocates anything (a corrupt header must not turn into a 100 GB allocation).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace occ::data {

// No benchmark comes near these; they only stop absurd headers.
inline constexpr int64_t kMaxSide = 32768;
inline constexpr int64_t kMaxPixels = int64_t(1) << 27;  // 134 Mpixel

struct DecodeLimits {
  int64_t max_side = kMaxSide;
  int64_t max_pixels = kMaxPixels;
};

// Reads a whole file; throws DataError("<path>: cannot open/read ...").
std::vector<uint8_t> read_bytes(const std::filesystem::path& path);
// Writes a whole file atomically (a temporary beside it, renamed over it); throws DataError
// on failure and leaves no partial file.
void write_bytes(const std::filesystem::path& path, const void* data, size_t n);
// Before any work: throws DataError naming the path and the `what` (e.g. "forward flow")
// when the file could not be written: the path is a folder, its folder is missing, or the
// folder refuses a new file (read-only, full, permissions).
void check_writable(const std::filesystem::path& path, const std::string& what);
void check_writable_folder(const std::filesystem::path& dir, const std::string& what);

// Throws DataError naming `what` when w x h is non-positive or beyond the limits.
void check_size(int64_t w, int64_t h, const std::string& what, const DecodeLimits& lim = {});

}  // namespace occ::data

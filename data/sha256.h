#pragma once
// SHA-256 (FIPS 180-4) of a byte string, as 64 lower-case hex digits: the content hash
// that keeps evaluation images out of the training photos (data/synth/photo_exclusions.h).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace occ::data {

std::string sha256_hex(const uint8_t* bytes, size_t n);
// Of a file's bytes; a DataError naming the file if it cannot be read.
std::string sha256_file(const std::filesystem::path& path);

}  // namespace occ::data

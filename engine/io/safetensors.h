#pragma once
// safetensors files (https://github.com/huggingface/safetensors): an 8-byte little-endian
// header length, a JSON header {name: {dtype, shape, data_offsets}, "__metadata__": {...}},
// then raw little-endian data. Only F32 tensors are written or accepted.
#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace occ {

class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StTensor {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> data;
};

struct StFile {
  std::map<std::string, std::string> metadata;
  std::vector<StTensor> tensors;  // in file order (writing: sorted by name, as torch does)
  const StTensor* find(const std::string& name) const;
  void add(std::string name, std::vector<int64_t> shape, std::vector<float> data);
};

// Writes to `path` atomically: a temporary file beside it, fsync, rename, fsync of the
// folder. A crash leaves either the old file or the new one, never a partial file.
void write_safetensors(const std::filesystem::path& path, const StFile& file);
// Reads and validates (header bounds, JSON, dtype, shapes against data lengths, offsets
// within the file). Throws FileError naming the file and the problem.
StFile read_safetensors(const std::filesystem::path& path);
// The same checks on a file already in memory; `path` only names it in errors.
StFile parse_safetensors(const uint8_t* bytes, size_t n, const std::filesystem::path& path);

// Writes bytes to path atomically (same protocol as write_safetensors).
void write_file_atomic(const std::filesystem::path& path, const std::string& bytes);

}  // namespace occ

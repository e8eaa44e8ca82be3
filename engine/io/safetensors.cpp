#include "engine/io/safetensors.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

namespace occ {
namespace {

constexpr uint64_t kMaxHeader = 100ull << 20;
constexpr uint64_t kMaxFile = 16ull << 30;

[[noreturn]] void fail(const std::filesystem::path& p, const std::string& what) {
  throw FileError(fmt::format("{}: {}", p.string(), what));
}

void write_all(int fd, const char* data, size_t n, const std::filesystem::path& p) {
  while (n > 0) {
    ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      fail(p, fmt::format("write failed: {}", std::strerror(errno)));
    }
    data += w;
    n -= size_t(w);
  }
}

}  // namespace

const StTensor* StFile::find(const std::string& name) const {
  for (const auto& t : tensors)
    if (t.name == name) return &t;
  return nullptr;
}

void StFile::add(std::string name, std::vector<int64_t> shape, std::vector<float> data) {
  tensors.push_back({std::move(name), std::move(shape), std::move(data)});
}

void write_file_atomic(const std::filesystem::path& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  fs::path tmp = dir / fmt::format(".{}.tmp{}", path.filename().string(), ::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, fmt::format("cannot create {}: {}", tmp.string(), std::strerror(errno)));
  try {
    write_all(fd, bytes.data(), bytes.size(), path);
    if (::fsync(fd) != 0) fail(path, fmt::format("fsync failed: {}", std::strerror(errno)));
  } catch (...) {
    ::close(fd);
    fs::remove(tmp, ec);
    throw;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    fs::remove(tmp, ec);
    fail(path, fmt::format("rename failed: {}", std::strerror(e)));
  }
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void write_safetensors(const std::filesystem::path& path, const StFile& file) {
  std::vector<const StTensor*> order;
  for (const auto& t : file.tensors) order.push_back(&t);
  std::sort(order.begin(), order.end(),
            [](const StTensor* a, const StTensor* b) { return a->name < b->name; });
  nlohmann::ordered_json header;
  if (!file.metadata.empty()) {
    nlohmann::ordered_json meta = nlohmann::ordered_json::object();
    for (const auto& [k, v] : file.metadata) meta[k] = v;
    header["__metadata__"] = meta;
  }
  uint64_t off = 0;
  for (const StTensor* t : order) {
    int64_t numel = 1;
    for (int64_t d : t->shape) numel *= d;
    if (numel != int64_t(t->data.size()))
      fail(path, fmt::format("tensor '{}' has {} values for a shape of {}", t->name, t->data.size(),
                             numel));
    if (t->name == "__metadata__") fail(path, "a tensor may not be named __metadata__");
    header[t->name] = {
        {"dtype", "F32"}, {"shape", t->shape}, {"data_offsets", {off, off + 4 * numel}}};
    off += 4 * uint64_t(numel);
  }
  std::string h = header.dump();
  while ((h.size() + 8) % 8) h.push_back(' ');
  std::string bytes;
  bytes.reserve(8 + h.size() + off);
  uint64_t n = h.size();
  for (int i = 0; i < 8; ++i) bytes.push_back(char((n >> (8 * i)) & 0xff));
  bytes += h;
  for (const StTensor* t : order)
    bytes.append(reinterpret_cast<const char*>(t->data.data()), 4 * t->data.size());
  write_file_atomic(path, bytes);
}

StFile read_safetensors(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail(path, "is a directory, not a safetensors file");
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    fail(path, "is not a regular file (a FIFO, socket or device?)");
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot open (missing or unreadable)");
  f.seekg(0, std::ios::end);
  const std::streamoff size = f.tellg();
  if (size < 0) fail(path, "cannot read");
  if (uint64_t(size) > kMaxFile)
    fail(path, fmt::format("{} bytes is beyond the {} GiB cap", size, kMaxFile >> 30));
  f.seekg(0);
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0 && !f.read(reinterpret_cast<char*>(bytes.data()), size)) fail(path, "read failed");
  return parse_safetensors(bytes.data(), bytes.size(), path);
}

StFile parse_safetensors(const uint8_t* bytes, size_t n, const std::filesystem::path& path) {
  const uint64_t size = n;
  if (size < 8) fail(path, fmt::format("truncated: {} bytes, not even a header length", size));
  uint64_t hlen = 0;
  for (int i = 0; i < 8; ++i) hlen |= uint64_t(bytes[i]) << (8 * i);
  if (hlen > kMaxHeader) fail(path, fmt::format("header length {} is absurd (> 100 MiB)", hlen));
  if (8 + hlen > size)
    fail(path, fmt::format("truncated: header of {} bytes but the file has {}", hlen, size));
  const std::string h(reinterpret_cast<const char*>(bytes) + 8, hlen);
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(h);
  } catch (const std::exception& e) {
    fail(path, fmt::format("header is not valid JSON ({})", e.what()));
  }
  if (!header.is_object()) fail(path, "header is not a JSON object");
  const uint64_t data_size = size - 8 - hlen;
  StFile out;
  struct Entry {
    std::string name;
    std::vector<int64_t> shape;
    uint64_t begin, end;
  };
  std::vector<Entry> entries;
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it.value().is_object()) fail(path, "__metadata__ is not an object");
      for (auto m = it.value().begin(); m != it.value().end(); ++m) {
        if (!m.value().is_string())
          fail(path, fmt::format("metadata '{}' is not a string", m.key()));
        out.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const auto& t = it.value();
    if (!t.is_object() || !t.contains("dtype") || !t.contains("shape") ||
        !t.contains("data_offsets"))
      fail(path, fmt::format("tensor '{}' lacks dtype, shape or data_offsets", it.key()));
    if (!t["dtype"].is_string() || t["dtype"].get<std::string>() != "F32")
      fail(path, fmt::format("tensor '{}' has dtype {} (only F32 is supported)", it.key(),
                             t["dtype"].dump()));
    Entry e{it.key(), {}, 0, 0};
    int64_t numel = 1;
    if (!t["shape"].is_array())
      fail(path, fmt::format("tensor '{}': shape is not a list", it.key()));
    for (const auto& d : t["shape"]) {
      if (!d.is_number_integer() || d.get<int64_t>() < 0 || d.get<int64_t>() > (int64_t(1) << 32))
        fail(path, fmt::format("tensor '{}': bad dimension {}", it.key(), d.dump()));
      e.shape.push_back(d.get<int64_t>());
      // Checked before the product, which could overflow (two dimensions of 2^32).
      if (e.shape.back() != 0 && numel > (int64_t(1) << 34) / e.shape.back())
        fail(path, fmt::format("tensor '{}' is absurdly large", it.key()));
      numel *= e.shape.back();
      if (numel > (int64_t(1) << 34))
        fail(path, fmt::format("tensor '{}' is absurdly large", it.key()));
    }
    const auto& o = t["data_offsets"];
    if (!o.is_array() || o.size() != 2 || !o[0].is_number_unsigned() || !o[1].is_number_unsigned())
      fail(path,
           fmt::format("tensor '{}': data_offsets must be two non-negative integers", it.key()));
    e.begin = o[0].get<uint64_t>();
    e.end = o[1].get<uint64_t>();
    if (e.begin > e.end || e.end > data_size)
      fail(path,
           fmt::format("tensor '{}': data [{}, {}) lies outside the {} data bytes (truncated?)",
                       it.key(), e.begin, e.end, data_size));
    if (e.end - e.begin != 4 * uint64_t(numel))
      fail(path, fmt::format("tensor '{}': {} bytes for {} F32 values", it.key(), e.end - e.begin,
                             numel));
    entries.push_back(std::move(e));
  }
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.begin < b.begin; });
  for (size_t i = 1; i < entries.size(); ++i)
    if (entries[i].begin < entries[i - 1].end)
      fail(path,
           fmt::format("tensors '{}' and '{}' overlap", entries[i - 1].name, entries[i].name));
  for (auto& e : entries) {
    StTensor t{e.name, e.shape, std::vector<float>((e.end - e.begin) / 4)};
    if (e.end > e.begin) std::memcpy(t.data.data(), bytes + 8 + hlen + e.begin, e.end - e.begin);
    out.tensors.push_back(std::move(t));
  }
  return out;
}

}  // namespace occ

#include "data/io_util.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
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
  // Written beside the target and renamed over it: a failed or interrupted write (disk
  // full, a signal) leaves no partial file under the final name.
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw DataError(fmt::format("{}: is a folder, cannot write a file there", path.string()));
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const fs::path tmp = dir / fmt::format(".{}.tmp{}", path.filename().string(), ::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f)
      throw DataError(
          fmt::format("{}: cannot create file ({})", path.string(), std::strerror(errno)));
    f.write(static_cast<const char*>(data), std::streamsize(n));
    f.flush();
    if (!f) {
      const int e = errno;
      f.close();
      fs::remove(tmp, ec);
      throw DataError(fmt::format("{}: write error ({})", path.string(), std::strerror(e)));
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code rm;
    fs::remove(tmp, rm);
    throw DataError(fmt::format("{}: cannot write file ({})", path.string(), ec.message()));
  }
}

void check_writable(const std::filesystem::path& path, const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw DataError(
        fmt::format("{}: is a folder, not a file name for the {}", path.string(), what));
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw DataError(fmt::format("{}: cannot write the {}: {} is a file, not a folder",
                                path.string(), what, dir.string()));
  if (!fs::is_directory(dir, ec))
    throw DataError(fmt::format("{}: cannot write the {}: folder {} does not exist", path.string(),
                                what, dir.string()));
  check_writable_folder(dir, what);
}

void check_writable_folder(const std::filesystem::path& dir, const std::string& what) {
  // access(W_OK) says yes to root on a read-only mount; creating a file is the real test.
  namespace fs = std::filesystem;
  const fs::path probe = dir / fmt::format(".occflow-write-test-{}", ::getpid());
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0)
    throw DataError(fmt::format("{}: cannot write the {} there ({})", dir.string(), what,
                                std::strerror(errno)));
  ::close(fd);
  std::error_code ec;
  fs::remove(probe, ec);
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

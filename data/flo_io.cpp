#include "data/flo_io.h"

#include <fmt/format.h>

#include <bit>
#include <cmath>
#include <cstring>

namespace occ::data {
namespace {

static_assert(std::endian::native == std::endian::little, "the .flo code assumes little-endian");

template <class T>
T load(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace

FlowField decode_flo(const uint8_t* b, size_t n, const std::string& name, const DecodeLimits& lim) {
  if (n < 12)
    throw DataError(fmt::format("{}: truncated .flo header ({} bytes, need 12)", name, n));
  float magic = load<float>(b);
  if (magic != kFloMagic) {
    // The first four bytes as text (with hex for the unprintable), as a user would look at
    // them: not as the float they happen to make.
    std::string seen;
    for (int i = 0; i < 4; ++i)
      seen += (b[i] >= 0x20 && b[i] < 0x7f && b[i] != '\\') ? std::string(1, char(b[i]))
                                                            : fmt::format("\\x{:02x}", b[i]);
    throw DataError(fmt::format(
        "{}: not a Middlebury .flo file (wrong magic: it starts with \"{}\", a .flo starts "
        "with \"PIEH\")",
        name, seen));
  }
  int64_t w = load<int32_t>(b + 4), h = load<int32_t>(b + 8);
  check_size(w, h, name, lim);
  const size_t need = 12 + size_t(w) * size_t(h) * 8;
  if (n < need)
    throw DataError(fmt::format("{}: truncated .flo data: {} x {} needs {} bytes, file has {}",
                                name, w, h, need, n));
  if (n > need)
    throw DataError(
        fmt::format("{}: {} trailing bytes after the {} x {} .flo data", name, n - need, w, h));
  FlowField f{int(w), int(h)};
  const size_t np = size_t(w) * h;
  float* u = f.u();
  float* v = f.v();
  const uint8_t* p = b + 12;
  for (size_t i = 0; i < np; ++i) {
    float a = load<float>(p + 8 * i), c = load<float>(p + 8 * i + 4);
    // !(x <= 1e9) also catches NaN.
    bool ok = std::fabs(a) <= 1e9f && std::fabs(c) <= 1e9f;
    u[i] = ok ? a : 0.f;
    v[i] = ok ? c : 0.f;
    f.valid[i] = ok ? 1 : 0;
  }
  return f;
}

FlowField read_flo(const std::filesystem::path& path) {
  auto bytes = read_bytes(path);
  return decode_flo(bytes.data(), bytes.size(), path.string());
}

std::vector<uint8_t> encode_flo(const FlowField& f) {
  if (f.w <= 0 || f.h <= 0 || f.data.size() != size_t(2) * f.w * f.h)
    throw DataError(fmt::format("encode_flo: malformed flow field {} x {}", f.w, f.h));
  const size_t np = size_t(f.w) * f.h;
  std::vector<uint8_t> out(12 + np * 8);
  int32_t w = f.w, h = f.h;
  std::memcpy(out.data(), &kFloMagic, 4);
  std::memcpy(out.data() + 4, &w, 4);
  std::memcpy(out.data() + 8, &h, 4);
  const bool has_valid = f.valid.size() == np;
  for (size_t i = 0; i < np; ++i) {
    bool ok = !has_valid || f.valid[i];
    float uv[2] = {ok ? f.u()[i] : kFloUnknown, ok ? f.v()[i] : kFloUnknown};
    std::memcpy(out.data() + 12 + 8 * i, uv, 8);
  }
  return out;
}

void write_flo(const std::filesystem::path& path, const FlowField& flow) {
  auto bytes = encode_flo(flow);
  write_bytes(path, bytes.data(), bytes.size());
}

}  // namespace occ::data

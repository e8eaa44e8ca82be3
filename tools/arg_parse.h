#pragma once
// Strict parsing of the pieces of flag values (lists, sizes) that CLI11 does not type:
// a whole token or nothing, so "64x64x64" or "a,b" is an error instead of a guess.
#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace occ::tools {

inline std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t p = 0;
  for (;;) {
    const size_t c = s.find(sep, p);
    out.push_back(s.substr(p, c == std::string::npos ? std::string::npos : c - p));
    if (c == std::string::npos) return out;
    p = c + 1;
  }
}

// True when the whole of s is a decimal integer that fits an int64.
inline bool parse_int(std::string_view s, int64_t& out) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && p == end;
}

// True when the whole of s is "HxW" with two integers (no trailing text, e.g. 64x64x64).
inline bool parse_hw(const std::string& s, int& h, int& w) {
  const std::vector<std::string> p = split(s, 'x');
  int64_t a = 0, b = 0;
  if (p.size() != 2 || !parse_int(p[0], a) || !parse_int(p[1], b) || a < INT32_MIN ||
      a > INT32_MAX || b < INT32_MIN || b > INT32_MAX)
    return false;
  h = int(a);
  w = int(b);
  return true;
}

// True when the whole of s is "N" (lo = hi = N) or "MIN-MAX", two integers.
inline bool parse_int_or_range(const std::string& s, int64_t& lo, int64_t& hi) {
  const std::vector<std::string> p = split(s, '-');
  if (p.size() == 1 && parse_int(p[0], lo)) {
    hi = lo;
    return true;
  }
  return p.size() == 2 && parse_int(p[0], lo) && parse_int(p[1], hi);
}

}  // namespace occ::tools

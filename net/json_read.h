#pragma once
// Strict reads of JSON config values, shared by the model and training configs: no bool
// read as a number, no 1.5 truncated to 1, no value narrowed out of its type's range, no
// NaN. A value that is not exactly a T is refused, naming what was expected.
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <vector>

namespace occ::net {

template <class T>
struct JsonKind {
  static std::string name() {
    if constexpr (std::is_same_v<T, bool>)
      return "true or false";
    else if constexpr (std::is_same_v<T, std::string>)
      return "a string";
    else if constexpr (std::is_integral_v<T>)
      return "an integer from " + std::to_string(std::numeric_limits<T>::min()) + " to " +
             std::to_string(std::numeric_limits<T>::max());
    else if constexpr (std::is_floating_point_v<T>)
      return "a finite number";
    else
      return "a list, each " + JsonKind<typename T::value_type>::name();
  }
};

// True (and out set) when v is exactly a T; out is untouched otherwise.
template <class T>
bool json_read(const nlohmann::json& v, T& out) {
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) return false;
    out = v.get<bool>();
    return true;
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (!v.is_string()) return false;
    out = v.get<std::string>();
    return true;
  } else if constexpr (std::is_integral_v<T>) {
    if (!v.is_number_integer()) return false;
    if (v.is_number_unsigned()) {
      const uint64_t u = v.get<uint64_t>();
      if (u > uint64_t(std::numeric_limits<T>::max())) return false;
      out = T(u);
      return true;
    }
    const int64_t i = v.get<int64_t>();
    if (i < 0 && !std::is_signed_v<T>) return false;
    if (i < int64_t(std::numeric_limits<T>::min())) return false;
    if (i > 0 && uint64_t(i) > uint64_t(std::numeric_limits<T>::max())) return false;
    out = T(i);
    return true;
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!v.is_number()) return false;
    const double d = v.get<double>();
    if (!std::isfinite(d) || std::fabs(d) > double(std::numeric_limits<T>::max())) return false;
    out = T(d);
    return true;
  } else {
    if (!v.is_array()) return false;
    T tmp;
    for (const auto& e : v) {
      typename T::value_type x{};
      if (!json_read(e, x)) return false;
      tmp.push_back(x);
    }
    out = std::move(tmp);
    return true;
  }
}

}  // namespace occ::net

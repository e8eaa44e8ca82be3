#include "engine/runtime/lavapipe_width.h"

#include <fmt/format.h>

#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <string_view>

namespace occ {
namespace {

bool cpu_has_avx512f() {
#if defined(__x86_64__) || defined(__i386__)
  return __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

// occflow's cache folder ($OCCFLOW_CACHE_DIR, else $XDG_CACHE_HOME/occflow, else
// ~/.cache/occflow), or empty.
std::filesystem::path occflow_cache_dir() {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("OCCFLOW_CACHE_DIR"); e && *e) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "occflow";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "occflow";
  return {};
}

LavapipeWidth decide(LavapipeWorkload workload) {
  LavapipeWidth w;
  if (const char* e = std::getenv("LP_NATIVE_VECTOR_WIDTH"); e && *e) {
    const std::string_view v(e);
    int bits = 0;
    auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), bits);
    if (ec == std::errc() && end == v.data() + v.size()) w.bits = bits;
  } else if (workload == LavapipeWorkload::kSteps && cpu_has_avx512f()) {
    w.bits = 512;
    w.chosen = true;
    setenv("LP_NATIVE_VECTOR_WIDTH", "512", 1);
  }
  const bool user_cache = [] {
    for (const char* name : {"MESA_SHADER_CACHE_DIR", "MESA_GLSL_CACHE_DIR"})
      if (const char* e = std::getenv(name); e && *e) return true;
    return false;
  }();
  if (w.bits != 256 && !user_cache) {
    const std::filesystem::path dir = occflow_cache_dir();
    if (!dir.empty()) {
      // (Mesa makes only the last folder of the path it appends, so this one must exist.)
      std::error_code ec;
      std::filesystem::create_directories(dir / fmt::format("mesa-lavapipe-{}", w.bits), ec);
      w.shader_cache = (dir / fmt::format("mesa-lavapipe-{}", w.bits)).string();
      setenv("MESA_SHADER_CACHE_DIR", w.shader_cache.c_str(), 1);
    }
  }
  return w;
}

}  // namespace

const LavapipeWidth& prepare_lavapipe_width(LavapipeWorkload workload) {
  static const LavapipeWidth w = decide(workload);
  return w;
}

}  // namespace occ

#include "engine/runtime/lavapipe_width.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "engine/runtime/cache_dir.h"

namespace occ {
namespace {

bool cpu_has_avx512f() {
#if defined(__x86_64__) || defined(__i386__)
  return __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

// The newest lavapipe occflow chooses 512 bits for: Mesa 22.3 (docs/BENCH.md).
constexpr int kMeasuredHeaderVersion = 230;

std::vector<std::string> split_paths(std::string_view list) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= list.size()) {
    const size_t end = std::min(list.find(':', start), list.size());
    if (end > start) out.emplace_back(list.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

// The ICD files the loader reads (its Linux search order, without VK_ADD_DRIVER_FILES).
std::vector<std::filesystem::path> icd_files() {
  namespace fs = std::filesystem;
  std::vector<fs::path> entries;
  bool explicit_list = false;
  for (const char* name : {"VK_DRIVER_FILES", "VK_ICD_FILENAMES"}) {
    if (const char* e = std::getenv(name); e && *e) {
      for (const std::string& p : split_paths(e)) entries.emplace_back(p);
      explicit_list = true;
      break;
    }
  }
  if (!explicit_list) {
    const char* cfg = std::getenv("XDG_CONFIG_DIRS");
    for (const std::string& d : split_paths(cfg && *cfg ? cfg : "/etc/xdg"))
      entries.push_back(fs::path(d) / "vulkan/icd.d");
    entries.emplace_back("/etc/vulkan/icd.d");
    if (const char* h = std::getenv("XDG_DATA_HOME"); h && *h)
      entries.push_back(fs::path(h) / "vulkan/icd.d");
    else if (const char* home = std::getenv("HOME"); home && *home)
      entries.push_back(fs::path(home) / ".local/share/vulkan/icd.d");
    const char* data = std::getenv("XDG_DATA_DIRS");
    for (const std::string& d : split_paths(data && *data ? data : "/usr/local/share:/usr/share"))
      entries.push_back(fs::path(d) / "vulkan/icd.d");
  }
  std::vector<fs::path> files;
  for (const fs::path& e : entries) {
    std::error_code ec;
    if (fs::is_directory(e, ec)) {
      for (const auto& f : fs::directory_iterator(e, ec))
        if (f.path().extension() == ".json") files.push_back(f.path());
    } else if (fs::is_regular_file(e, ec)) {
      files.push_back(e);
    }
  }
  return files;
}

LavapipeWidth decide(LavapipeWorkload workload) {
  LavapipeWidth w;
  w.why = "the driver's default";
  if (const char* e = std::getenv("LP_NATIVE_VECTOR_WIDTH"); e && *e) {
    const std::string_view v(e);
    int bits = 0;
    auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), bits);
    if (ec == std::errc() && end == v.data() + v.size()) w.bits = bits;
    w.why = "LP_NATIVE_VECTOR_WIDTH";
  } else if (workload == LavapipeWorkload::kSteps && cpu_has_avx512f()) {
    const int header = lavapipe_icd_header_version();
    if (header >= 0 && header <= kMeasuredHeaderVersion) {
      w.bits = 512;
      w.chosen = true;
      w.why = "occflow's choice on this AVX-512 CPU; LP_NATIVE_VECTOR_WIDTH=256 for 256";
      setenv("LP_NATIVE_VECTOR_WIDTH", "512", 1);
    } else if (header > kMeasuredHeaderVersion) {
      w.why = fmt::format(
          "the driver's default: this lavapipe (Vulkan header {} in its ICD file) is newer than "
          "Mesa 22's, the one occflow measured faster at 512 bits; LP_NATIVE_VECTOR_WIDTH=512 for "
          "512",
          header);
    }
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

int lavapipe_icd_header_version() {
  int best = -1;
  for (const std::filesystem::path& f : icd_files()) {
    try {
      std::ifstream in(f);
      const nlohmann::json j = nlohmann::json::parse(in);
      const std::string lib = j.at("ICD").at("library_path").get<std::string>();
      if (lib.find("vulkan_lvp") == std::string::npos) continue;
      const std::string api = j.at("ICD").at("api_version").get<std::string>();
      const size_t dot = api.rfind('.');
      if (dot == std::string::npos) continue;
      int patch = -1;
      auto [end, ec] = std::from_chars(api.data() + dot + 1, api.data() + api.size(), patch);
      if (ec == std::errc() && end == api.data() + api.size()) best = std::max(best, patch);
    } catch (const std::exception&) {
      // Not an ICD file occflow can read: the loader decides about it, not this choice.
    }
  }
  return best;
}

const LavapipeWidth& prepare_lavapipe_width(LavapipeWorkload workload) {
  static const LavapipeWidth w = decide(workload);
  return w;
}

}  // namespace occ

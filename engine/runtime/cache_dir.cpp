#include "engine/runtime/cache_dir.h"

#include <cstdlib>

namespace occ {

std::filesystem::path occflow_cache_dir() {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("OCCFLOW_CACHE_DIR"); e && *e) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "occflow";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "occflow";
  return {};
}

}  // namespace occ

#pragma once
// occflow's cache folder: $OCCFLOW_CACHE_DIR, else $XDG_CACHE_HOME/occflow, else
// ~/.cache/occflow; empty where none of those is set. The pipeline cache and lavapipe's
// per-width Mesa shader caches live there.
#include <filesystem>

namespace occ {

std::filesystem::path occflow_cache_dir();

}  // namespace occ

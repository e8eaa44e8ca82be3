#pragma once
// The model `infer`, `eval` and `render` use when no --model is given: the shipped
// models/default.safetensors (scripts/train_default_model.sh reproduces it), looked up
// beside the executable (build/occflow -> models/, an install's share/occflow/models/)
// and then in the source tree the binary was built from.
#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace occ::tools {

inline std::vector<std::filesystem::path> default_model_candidates() {
  namespace fs = std::filesystem;
  std::vector<fs::path> c;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    c.push_back(exe.parent_path().parent_path() / "models/default.safetensors");
    c.push_back(exe.parent_path().parent_path() / "share/occflow/models/default.safetensors");
  }
  c.push_back(fs::path(OCCFLOW_SOURCE_DIR) / "models/default.safetensors");
  return c;
}

// `given` when set (other than "default"); else the default model, announced on stderr (so a user
// knows which weights made the flow). Throws naming the places looked in when there is none.
inline std::string resolve_model(const std::string& given) {
  if (!given.empty() && given != "default") return given;
  std::string tried;
  for (const auto& p : default_model_candidates()) {
    if (std::filesystem::is_regular_file(p)) {
      fmt::print(stderr, "occflow: model {} (the default; --model picks another)\n", p.string());
      return p.string();
    }
    tried += (tried.empty() ? "" : ", ") + p.string();
  }
  throw std::invalid_argument(
      fmt::format("no --model given and no default model found (looked in {})", tried));
}

}  // namespace occ::tools

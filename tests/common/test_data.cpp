#include "tests/common/test_data.h"

#include <cstdlib>
#include <random>

namespace occ::testing {

std::filesystem::path shared_data_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("OCCFLOW_TEST_DATA"); env && *env && fs::is_directory(env))
    return fs::path(env);
  for (const char* cand : {"../shared/data", "../../shared/data", "../../../shared/data"})
    if (fs::is_directory(cand)) return fs::absolute(cand);
  return {};
}

std::filesystem::path shipped_model() {
  const char* s = std::getenv("OCCFLOW_SOURCE_DIR");
  return std::filesystem::path(s && *s ? s : ".") / "models/default.safetensors";
}

std::filesystem::path temp_dir(const std::string& tag) {
  namespace fs = std::filesystem;
  std::random_device rd;
  fs::path p = fs::temp_directory_path() / ("occflow-test-" + tag + "-" + std::to_string(rd()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

}  // namespace occ::testing

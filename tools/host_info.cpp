#include "tools/host_info.h"

#include <fmt/format.h>

#include <fstream>
#include <thread>

namespace occ::tools {

std::string host_cpu() {
  std::ifstream f("/proc/cpuinfo");
  std::string line, model, flags;
  while (std::getline(f, line) && (model.empty() || flags.empty())) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, line.find_last_not_of(" \t", colon - 1) + 1);
    const std::string value = colon + 2 <= line.size() ? line.substr(colon + 2) : "";
    if (key == "model name" && model.empty()) model = value;
    if (key == "flags" && flags.empty()) flags = " " + value + " ";
  }
  if (model.empty()) return "unknown";
  const char* isa = flags.find(" avx512f ") != std::string::npos ? "avx512f"
                    : flags.find(" avx2 ") != std::string::npos  ? "avx2"
                                                                 : "no avx2";
  return fmt::format("{} ({} cores, {})", model, std::thread::hardware_concurrency(), isa);
}

}  // namespace occ::tools

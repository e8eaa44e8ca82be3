#pragma once
// The run's machine-readable log: one JSON object per line (docs/TRAINING.md lists the
// fields), flushed after every record so a killed run keeps what it logged.
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace occ::train {

class RunLog {
 public:
  // append: continue an existing log (resume), else start a new one.
  RunLog(const std::filesystem::path& path, bool append);
  void write(const nlohmann::json& record);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::ofstream out_;
};

}  // namespace occ::train

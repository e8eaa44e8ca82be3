#pragma once
// The run's machine-readable log: one JSON object per line (docs/TRAINING.md lists the
// fields), flushed after every record so a killed run keeps what it logged.
#include <filesystem>
#include <fstream>
#include <functional>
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

// Calls fn with each record of a log, in order (blank lines skipped). Throws
// std::runtime_error naming the file when it cannot be opened, or the line that is not JSON.
void for_each_record(const std::filesystem::path& log,
                     const std::function<void(const nlohmann::json&)>& fn);

}  // namespace occ::train

#include "train/run_log.h"

#include <fmt/format.h>

namespace occ::train {

RunLog::RunLog(const std::filesystem::path& path, bool append) : path_(path) {
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  out_.open(path, append ? std::ios::app : std::ios::trunc);
  if (!out_)
    throw std::runtime_error(
        fmt::format("{}: cannot open the training log for writing", path.string()));
}

void RunLog::write(const nlohmann::json& record) {
  out_ << record.dump() << "\n";
  out_.flush();
  if (!out_)
    throw std::runtime_error(
        fmt::format("{}: cannot write the training log (disk full or read-only?)", path_.string()));
}

void for_each_record(const std::filesystem::path& log,
                     const std::function<void(const nlohmann::json&)>& fn) {
  std::ifstream f(log);
  if (!f) throw std::runtime_error(fmt::format("{}: cannot open the training log", log.string()));
  std::string line;
  for (int lineno = 1; std::getline(f, line); ++lineno) {
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const std::exception&) {
      throw std::runtime_error(fmt::format("{}:{}: not a JSON line", log.string(), lineno));
    }
    fn(j);
  }
}

}  // namespace occ::train

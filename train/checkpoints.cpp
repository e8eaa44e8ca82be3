#include "train/checkpoints.h"

#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <iterator>

#include "engine/io/safetensors.h"

namespace occ::train {
namespace fs = std::filesystem;

namespace {
void copy_atomic(const fs::path& from, const fs::path& to) {
  std::ifstream f(from, std::ios::binary);
  if (!f) throw std::runtime_error(fmt::format("{}: cannot read the checkpoint", from.string()));
  std::string bytes((std::istreambuf_iterator<char>(f)), {});
  write_file_atomic(to, bytes);
}
}  // namespace

CheckpointFolder::CheckpointFolder(fs::path dir, int keep_last)
    : dir_(std::move(dir)), keep_(keep_last) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec)
    throw std::runtime_error(
        fmt::format("{}: cannot create the checkpoint folder: {}", dir_.string(), ec.message()));
  remove_stale_temporaries();
}

int CheckpointFolder::remove_stale_temporaries() const {
  // write_file_atomic writes ".NAME.tmpPID" and renames it; a run killed mid-write leaves
  // one of full size behind. Those of processes still alive are another writer's.
  int removed = 0;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string n = e.path().filename().string();
    const size_t t = n.rfind(".tmp");
    if (n.empty() || n[0] != '.' || t == std::string::npos || t + 4 >= n.size() ||
        n.find_first_not_of("0123456789", t + 4) != std::string::npos)
      continue;
    const long pid = std::strtol(n.c_str() + t + 4, nullptr, 10);
    if (pid > 0 && pid != long(::getpid()) && ::kill(pid_t(pid), 0) == 0) continue;
    std::error_code rm;
    if (fs::remove(e.path(), rm)) ++removed;
  }
  if (removed)
    fmt::print(stderr,
               "occflow: removed {} partial checkpoint file{} of an interrupted write in {}\n",
               removed, removed == 1 ? "" : "s", dir_.string());
  return removed;
}

fs::path CheckpointFolder::step_path(int step) const {
  return dir_ / fmt::format("step-{:08d}.safetensors", step);
}

std::vector<int> CheckpointFolder::steps_on_disk() const {
  std::vector<int> s;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir_, ec)) {
    int step = 0;
    std::string n = e.path().filename().string();
    if (std::sscanf(n.c_str(), "step-%d.safetensors", &step) == 1 && n.size() == 25)
      s.push_back(step);
  }
  std::sort(s.begin(), s.end());
  return s;
}

void CheckpointFolder::committed(int step) {
  copy_atomic(step_path(step), last());
  auto s = steps_on_disk();
  std::error_code ec;
  while (int(s.size()) > keep_) {
    fs::remove(step_path(s.front()), ec);
    s.erase(s.begin());
  }
}

void CheckpointFolder::mark_best(int step) {
  copy_atomic(step_path(step), best());
}

}  // namespace occ::train

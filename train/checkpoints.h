#pragma once
// The run folder's checkpoints: step-numbered ones (the last K kept), `last.safetensors`
// (always the newest) and `best.safetensors` (lowest validation EPE so far). Opening the
// folder removes what interrupted writes left.
#include <filesystem>
#include <string>
#include <vector>

namespace occ::train {

class CheckpointFolder {
 public:
  CheckpointFolder(std::filesystem::path dir, int keep_last);
  std::filesystem::path step_path(int step) const;
  std::filesystem::path last() const { return dir_ / "last.safetensors"; }
  std::filesystem::path best() const { return dir_ / "best.safetensors"; }
  // After step_path(step) was written: copy to last, drop old step files beyond K.
  void committed(int step);
  // Copies the newest step checkpoint to best (atomically).
  void mark_best(int step);
  std::vector<int> steps_on_disk() const;
  // Deletes the temporaries of writes a killed run left behind (done on construction);
  // returns how many.
  int remove_stale_temporaries() const;

 private:
  std::filesystem::path dir_;
  int keep_;
};

}  // namespace occ::train

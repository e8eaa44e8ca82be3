#pragma once
// A dataset is an indexed list of frame pairs in a benchmark's own folder layout.
// get() is const and thread-safe, so the background loader can call it from many threads.
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "data/types.h"

namespace occ::data {

class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual size_t size() const = 0;
  virtual Sample get(size_t i) const = 0;
  virtual std::string name() const = 0;
  // Whether samples carry ground-truth flow (a split without GT, frames, video: false).
  virtual bool has_ground_truth() const = 0;
};

struct DatasetOptions {
  int stride = 1;  // frames / video: pairs (i, i + stride)
};

// kind: chairs | synth | sintel-clean | sintel-final | kitti2012 | kitti2015 | middlebury |
// frames | video. split depends on the kind (see docs/DATA.md): "" picks the labelled
// training split; for frames / video it may be "stride=N" (or just "N").
// Throws DataError for an unknown kind or split, a missing root, or an empty dataset.
std::unique_ptr<Dataset> open_dataset(const std::string& kind, const std::filesystem::path& root,
                                      const std::string& split = "");
std::unique_ptr<Dataset> open_dataset(const std::string& kind, const std::filesystem::path& root,
                                      const std::string& split, const DatasetOptions& opt);

// Pairs [first, end) of `ds` (end clamped to its size), numbered from 0. Throws DataError
// naming `what` when the range is empty.
std::shared_ptr<const Dataset> pair_range(std::shared_ptr<const Dataset> ds, size_t first,
                                          size_t end, const std::string& what);

// One pair held in memory, its frames only (its name, img1 and img2; no ground truth):
// what test-time adaptation trains on, so that no ground truth can reach it.
std::shared_ptr<const Dataset> frames_only(const Sample& s);

// The kinds open_dataset knows, for --help texts.
std::vector<std::string> dataset_kinds();

}  // namespace occ::data

#pragma once
// The common case: each sample is a set of files on disk. Readers of the individual
// benchmarks only list the files; loading and cross-checking sizes happens here.
#include <filesystem>
#include <string>
#include <vector>

#include "data/dataset.h"

namespace occ::data {

struct PairFiles {
  std::string name;
  std::filesystem::path img1, img2;
  std::filesystem::path flow;             // .flo or KITTI .png; empty = none
  std::filesystem::path flow_noc;         // KITTI: with flow (= flow_occ) gives the occlusion mask
  std::filesystem::path flow_b;           // backward flow (.flo)
  std::filesystem::path occ, occ_b, oof;  // masks, non-zero = set
  std::filesystem::path invalid;          // Sintel's invalid mask (Sample::invalid)
};

class PairDataset : public Dataset {
 public:
  PairDataset(std::string name, std::vector<PairFiles> files);
  size_t size() const override { return files_.size(); }
  Sample get(size_t i) const override;
  std::string name() const override { return name_; }
  bool has_ground_truth() const override;
  const PairFiles& files(size_t i) const { return files_.at(i); }

 private:
  std::string name_;
  std::vector<PairFiles> files_;
};

// A flow file by extension: .flo or a KITTI 16-bit .png.
FlowField read_flow_file(const std::filesystem::path& p);

// Sorted regular files in dir (empty when dir is missing).
std::vector<std::filesystem::path> list_files(const std::filesystem::path& dir);
std::vector<std::filesystem::path> list_dirs(const std::filesystem::path& dir);
bool is_image_file(const std::filesystem::path& p);

}  // namespace occ::data

// KITTI 2012 (ROOT/training/colored_0) and 2015 (ROOT/training/image_2): pairs NNNNNN_10.png,
// NNNNNN_11.png with flow_occ/NNNNNN_10.png (all pixels) and flow_noc/NNNNNN_10.png
// (non-occluded). With both, a pixel valid in flow_occ but not in flow_noc is marked
// occluded. The multi-view extension (NNNNNN_00 .. _20 in the same folders) gives
// unlabelled training pairs.
#include <fmt/format.h>

#include <map>
#include <regex>

#include "data/datasets/datasets.h"
#include "data/datasets/pair_dataset.h"

namespace occ::data {
namespace fs = std::filesystem;

namespace {

// seq -> frame number -> path, for one image folder.
std::map<std::string, std::map<int, fs::path>> scan_frames(const fs::path& dir) {
  static const std::regex re(R"((\d{6})_(\d{2})\.png)");
  std::map<std::string, std::map<int, fs::path>> seqs;
  for (const auto& p : list_files(dir)) {
    std::smatch m;
    std::string fname = p.filename().string();
    if (std::regex_match(fname, m, re)) seqs[m[1]][std::stoi(m[2])] = p;
  }
  return seqs;
}

}  // namespace

std::unique_ptr<Dataset> open_kitti(const fs::path& root, int year, const std::string& split) {
  const std::string img = year == 2012 ? "colored_0" : "image_2";
  const std::string name = fmt::format("kitti{}", year);
  std::vector<PairFiles> files;
  if (split.empty() || split == "training" || split == "train" || split == "testing" ||
      split == "test") {
    const bool train = split.empty() || split == "training" || split == "train";
    const fs::path base = root / (train ? "training" : "testing");
    if (!fs::is_directory(base / img))
      throw DataError(
          fmt::format("{}: no KITTI {} folder {}", root.string(), year, (base / img).string()));
    for (auto& [seq, frames] : scan_frames(base / img)) {
      if (!frames.count(10) && !frames.count(11)) continue;
      if (!frames.count(10) || !frames.count(11))
        throw DataError(fmt::format("{}: sequence {} has frame {} but not frame {}",
                                    (base / img).string(), seq, frames.count(10) ? "_10" : "_11",
                                    frames.count(10) ? "_11" : "_10"));
      PairFiles f;
      f.name = seq;
      f.img1 = frames[10];
      f.img2 = frames[11];
      if (train) {
        auto occ = base / "flow_occ" / (seq + "_10.png");
        auto noc = base / "flow_noc" / (seq + "_10.png");
        if (fs::exists(occ)) {
          f.flow = occ;
          if (fs::exists(noc)) f.flow_noc = noc;
        } else if (fs::exists(noc)) {
          f.flow = noc;  // no occlusion mask can be derived
        } else {
          throw DataError(fmt::format("{}: no flow_occ or flow_noc ground truth", f.img1.string()));
        }
      }
      files.push_back(std::move(f));
    }
    return std::make_unique<PairDataset>(fmt::format("{}-{}", name, train ? "training" : "testing"),
                                         std::move(files));
  }
  if (split == "multiview") {
    // Every consecutive pair of training and testing, except those touching frames 10 and
    // 11 of training (the evaluation pairs must stay out of unsupervised training).
    for (const char* part : {"training", "testing"}) {
      for (auto& [seq, frames] : scan_frames(root / part / img)) {
        for (auto& [k, p] : frames) {
          if (!frames.count(k + 1)) continue;
          if (std::string(part) == "training" && k + 1 >= 10 && k <= 11) continue;
          PairFiles f;
          f.name = fmt::format("{}/{}_{:02d}", part, seq, k);
          f.img1 = p;
          f.img2 = frames[k + 1];
          files.push_back(std::move(f));
        }
      }
    }
    if (files.empty())
      throw DataError(fmt::format("{}: no KITTI {} multi-view frame pairs", root.string(), year));
    return std::make_unique<PairDataset>(name + "-multiview", std::move(files));
  }
  throw DataError(fmt::format("{}: unknown KITTI split '{}' (training, testing, multiview)",
                              root.string(), split));
}

}  // namespace occ::data

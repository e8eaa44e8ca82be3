// MPI-Sintel: ROOT/{training,test}/{clean,final}/SCENE/frame_NNNN.png, with (training only)
// ROOT/training/flow/SCENE/frame_NNNN.flo, occlusions/SCENE/frame_NNNN.png and
// invalid/SCENE/frame_NNNN.png, all named after the pair's first frame. Pairs are the
// consecutive frames of each scene.
#include <fmt/format.h>

#include "data/datasets/datasets.h"
#include "data/datasets/pair_dataset.h"

namespace occ::data {
namespace fs = std::filesystem;

std::unique_ptr<Dataset> open_sintel(const fs::path& root, const std::string& pass,
                                     const std::string& split) {
  std::string sub;
  if (split.empty() || split == "training" || split == "train")
    sub = "training";
  else if (split == "test")
    sub = "test";
  else
    throw DataError(
        fmt::format("{}: unknown Sintel split '{}' (training, test)", root.string(), split));
  const fs::path dir = root / sub / pass;
  if (!fs::is_directory(dir))
    throw DataError(fmt::format("{}: no Sintel {} {} folder ({} missing)", root.string(), sub, pass,
                                dir.string()));
  const bool gt = sub == "training";
  std::vector<PairFiles> files;
  for (const auto& scene_dir : list_dirs(dir)) {
    const std::string scene = scene_dir.filename().string();
    std::vector<fs::path> frames;
    for (const auto& p : list_files(scene_dir))
      if (p.extension() == ".png") frames.push_back(p);
    for (size_t k = 0; k + 1 < frames.size(); ++k) {
      PairFiles f;
      const std::string stem = frames[k].stem().string();
      f.name = scene + "/" + stem;
      f.img1 = frames[k];
      f.img2 = frames[k + 1];
      if (gt) {
        auto flow = root / "training" / "flow" / scene / (stem + ".flo");
        auto occ = root / "training" / "occlusions" / scene / (stem + ".png");
        auto inv = root / "training" / "invalid" / scene / (stem + ".png");
        if (!fs::exists(flow))
          throw DataError(
              fmt::format("{}: ground truth {} is missing", frames[k].string(), flow.string()));
        f.flow = flow;
        if (fs::exists(occ)) f.occ = occ;
        if (fs::exists(inv)) f.invalid = inv;
      }
      files.push_back(std::move(f));
    }
  }
  if (files.empty()) throw DataError(fmt::format("{}: no Sintel frame pairs", dir.string()));
  return std::make_unique<PairDataset>(fmt::format("sintel-{}-{}", pass, sub), std::move(files));
}

}  // namespace occ::data

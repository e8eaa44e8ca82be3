// Middlebury: ROOT/SCENE/frame10.png, frame11.png, flow10.flo, or the official split layout
// ROOT/other-data/SCENE/frame1x.png with ROOT/other-gt-flow/SCENE/flow10.flo.
#include <fmt/format.h>

#include "data/datasets/datasets.h"
#include "data/datasets/pair_dataset.h"

namespace occ::data {
namespace fs = std::filesystem;

std::unique_ptr<Dataset> open_middlebury(const fs::path& root) {
  const bool official = fs::is_directory(root / "other-data");
  const fs::path frames_root = official ? root / "other-data" : root;
  std::vector<PairFiles> files;
  for (const auto& scene : list_dirs(frames_root)) {
    const bool a = fs::exists(scene / "frame10.png"), b = fs::exists(scene / "frame11.png");
    if (!a && !b) continue;  // not a scene folder
    if (!a || !b)
      throw DataError(fmt::format("{}: scene has {} but not {}", scene.string(),
                                  a ? "frame10.png" : "frame11.png",
                                  a ? "frame11.png" : "frame10.png"));
    PairFiles f;
    f.name = scene.filename().string();
    f.img1 = scene / "frame10.png";
    f.img2 = scene / "frame11.png";
    auto flow = official ? root / "other-gt-flow" / f.name / "flow10.flo" : scene / "flow10.flo";
    if (fs::exists(flow)) f.flow = flow;
    files.push_back(std::move(f));
  }
  if (files.empty())
    throw DataError(
        fmt::format("{}: no Middlebury scenes (SCENE/frame10.png, frame11.png)", root.string()));
  return std::make_unique<PairDataset>("middlebury", std::move(files));
}

}  // namespace occ::data

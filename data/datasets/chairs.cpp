// Flying Chairs (and the synth generator's output, which uses the same layout).
// Release layout: ROOT/data/NNNNN_img1.ppm, _img2.ppm, _flow.flo, with
// ROOT/FlyingChairs_train_val.txt holding one line per sample (1 = train, 2 = validation).
// Also accepted, in ROOT itself or ROOT/data: the examples naming NNNNNNN-img0.ppm,
// -img1.ppm, -gt.flo, and the ChairsOcc naming NNNNNNN-img_0.png, -img_1.png, -flow_01.flo,
// -flow_10.flo, -occ_01.png, -occ_10.png. Synth adds _flow_b.flo, _occ.png, _occ_b.png,
// _oof.png next to the release names.
#include <fmt/format.h>

#include <fstream>
#include <map>
#include <regex>

#include "data/datasets/datasets.h"
#include "data/datasets/pair_dataset.h"

namespace occ::data {
namespace fs = std::filesystem;

namespace {

fs::path if_exists(const fs::path& p) {
  return fs::exists(p) ? p : fs::path();
}

// Collects samples of one naming scheme from dir, keyed by their number.
void scan(const fs::path& dir, std::map<long long, PairFiles>& out) {
  static const std::regex release(R"((\d+)_img1\.ppm)"), example(R"((\d+)-img0\.ppm)"),
      occ_style(R"((\d+)-img_0\.png)");
  for (const auto& p : list_files(dir)) {
    const std::string fname = p.filename().string();
    std::smatch m;
    PairFiles f;
    std::string id;
    if (std::regex_match(fname, m, release)) {
      id = m[1];
      f.img1 = p;
      f.img2 = dir / (id + "_img2.ppm");
      f.flow = if_exists(dir / (id + "_flow.flo"));
      f.flow_b = if_exists(dir / (id + "_flow_b.flo"));
      f.occ = if_exists(dir / (id + "_occ.png"));
      f.occ_b = if_exists(dir / (id + "_occ_b.png"));
      f.oof = if_exists(dir / (id + "_oof.png"));
    } else if (std::regex_match(fname, m, example)) {
      id = m[1];
      f.img1 = p;
      f.img2 = dir / (id + "-img1.ppm");
      f.flow = if_exists(dir / (id + "-gt.flo"));
    } else if (std::regex_match(fname, m, occ_style)) {
      id = m[1];
      f.img1 = p;
      f.img2 = dir / (id + "-img_1.png");
      f.flow = if_exists(dir / (id + "-flow_01.flo"));
      f.flow_b = if_exists(dir / (id + "-flow_10.flo"));
      f.occ = if_exists(dir / (id + "-occ_01.png"));
      f.occ_b = if_exists(dir / (id + "-occ_10.png"));
    } else {
      continue;
    }
    if (!fs::exists(f.img2))
      throw DataError(
          fmt::format("{}: its second frame {} is missing", p.string(), f.img2.string()));
    long long key = std::stoll(id.size() > 15 ? id.substr(id.size() - 15) : id);
    f.name = id;
    if (out.count(key))
      throw DataError(
          fmt::format("{}: sample number {} appears twice in {}", p.string(), id, dir.string()));
    out.emplace(key, std::move(f));
  }
  // A sample's other files without its first frame: the pair would vanish silently.
  static const std::regex orphan(
      R"((\d+)(_img2\.ppm|_flow\.flo|-img1\.ppm|-gt\.flo|-img_1\.png|-flow_01\.flo))");
  for (const auto& p : list_files(dir)) {
    const std::string fname = p.filename().string();
    std::smatch m;
    if (!std::regex_match(fname, m, orphan)) continue;
    const std::string id = m[1];
    const long long key = std::stoll(id.size() > 15 ? id.substr(id.size() - 15) : id);
    if (!out.count(key))
      throw DataError(
          fmt::format("{}: sample {} has this file but no first frame ({}, {} or {} is missing)",
                      p.string(), id, id + "_img1.ppm", id + "-img0.ppm", id + "-img_0.png"));
  }
}

}  // namespace

std::unique_ptr<Dataset> open_chairs(const fs::path& root, const std::string& split,
                                     const std::string& name) {
  if (!fs::is_directory(root))
    throw DataError(fmt::format("{}: {} root is not a folder", root.string(), name));
  std::map<long long, PairFiles> found;
  const fs::path data_dir = root / "data";
  scan(fs::is_directory(data_dir) ? data_dir : root, found);
  if (found.empty())
    throw DataError(fmt::format(
        "{}: no Flying Chairs samples (NNNNN_img1.ppm, NNNNNNN-img0.ppm or NNNNNNN-img_0.png)",
        root.string()));
  std::vector<PairFiles> all;
  for (auto& [k, f] : found) all.push_back(std::move(f));

  int want = 0;
  if (split == "train" || split == "training")
    want = 1;
  else if (split == "val" || split == "validation")
    want = 2;
  else if (!split.empty() && split != "all")
    throw DataError(
        fmt::format("{}: unknown {} split '{}' (train, val, all)", root.string(), name, split));
  if (want == 0) return std::make_unique<PairDataset>(name, std::move(all));

  fs::path list = root / "FlyingChairs_train_val.txt";
  if (!fs::exists(list)) list = data_dir / "FlyingChairs_train_val.txt";
  std::ifstream in(list);
  if (!in)
    throw DataError(fmt::format("{}: split '{}' needs FlyingChairs_train_val.txt, not found",
                                root.string(), split));
  std::vector<int> tags;
  std::string line;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    size_t b = line.find_first_not_of(" \t");
    char c = line[b];
    if (c != '1' && c != '2')
      throw DataError(fmt::format("{}: line {} is '{}', expected 1 or 2", list.string(),
                                  tags.size() + 1, line));
    tags.push_back(c - '0');
  }
  if (tags.size() != all.size())
    throw DataError(fmt::format("{}: {} lines but {} samples in {}", list.string(), tags.size(),
                                all.size(), root.string()));
  std::vector<PairFiles> sel;
  for (size_t i = 0; i < all.size(); ++i)
    if (tags[i] == want) sel.push_back(std::move(all[i]));
  return std::make_unique<PairDataset>(fmt::format("{}-{}", name, want == 1 ? "train" : "val"),
                                       std::move(sel));
}

}  // namespace occ::data

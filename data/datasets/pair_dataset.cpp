#include "data/datasets/pair_dataset.h"

#include <fmt/format.h>

#include <algorithm>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"

namespace occ::data {
namespace fs = std::filesystem;

FlowField read_flow_file(const fs::path& p) {
  auto ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".flo") return read_flo(p);
  if (ext == ".png") return read_kitti_flow(p);
  throw DataError(fmt::format("{}: unknown flow format (expected .flo or KITTI .png)", p.string()));
}

namespace {

bool is_data_file_name(const fs::path& p) {
  auto ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return is_image_file(p) || ext == ".flo";
}

}  // namespace

std::vector<fs::path> list_files(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec)) {
      out.push_back(e.path());
      continue;
    }
    // A frame or flow name that is not a readable file would otherwise drop its pair from
    // the dataset without a word.
    if (!is_data_file_name(e.path())) continue;
    if (e.is_symlink(ec) && !fs::exists(e.path(), ec))
      throw DataError(fmt::format("{}: a dangling symbolic link (its target {} does not exist)",
                                  e.path().string(), fs::read_symlink(e.path(), ec).string()));
    if (e.is_directory(ec))
      throw DataError(
          fmt::format("{}: a folder where a frame or flow file is expected", e.path().string()));
    throw DataError(
        fmt::format("{}: not a regular file (a FIFO, socket or device?)", e.path().string()));
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> list_dirs(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_directory(ec)) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

bool is_image_file(const fs::path& p) {
  auto ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".ppm" || ext == ".pgm" || ext == ".jpg" || ext == ".jpeg" ||
         ext == ".bmp";
}

PairDataset::PairDataset(std::string name, std::vector<PairFiles> files)
    : name_(std::move(name)), files_(std::move(files)) {}

bool PairDataset::has_ground_truth() const {
  return std::any_of(files_.begin(), files_.end(),
                     [](const PairFiles& f) { return !f.flow.empty(); });
}

namespace {

void check_same(int w, int h, int w2, int h2, const fs::path& ref, const fs::path& other) {
  if (w != w2 || h != h2)
    throw DataError(fmt::format("{}: size {} x {} does not match {} ({} x {})", other.string(), w2,
                                h2, ref.string(), w, h));
}

Mask load_mask(const fs::path& p, const Image& ref, const fs::path& ref_path) {
  Mask m = read_mask(p);
  check_same(ref.w, ref.h, m.w, m.h, ref_path, p);
  return m;
}

}  // namespace

Sample PairDataset::get(size_t i) const {
  const PairFiles& f = files_.at(i);
  Sample s;
  s.name = f.name;
  s.img1 = read_image(f.img1);
  s.img2 = read_image(f.img2);
  check_same(s.img1.w, s.img1.h, s.img2.w, s.img2.h, f.img1, f.img2);
  if (!f.flow.empty()) {
    s.flow = read_flow_file(f.flow);
    check_same(s.img1.w, s.img1.h, s.flow->w, s.flow->h, f.img1, f.flow);
    if (!f.invalid.empty()) s.invalid = load_mask(f.invalid, s.img1, f.img1);
    if (!f.flow_noc.empty()) {
      // KITTI: a pixel valid in flow_occ but not in flow_noc is occluded.
      FlowField noc = read_flow_file(f.flow_noc);
      check_same(s.img1.w, s.img1.h, noc.w, noc.h, f.img1, f.flow_noc);
      Mask occ(noc.w, noc.h);
      for (size_t k = 0; k < occ.data.size(); ++k)
        occ.data[k] = (s.flow->valid[k] && !noc.valid[k]) ? 1 : 0;
      s.occ = std::move(occ);
    }
  }
  if (!f.flow_b.empty()) {
    s.flow_b = read_flow_file(f.flow_b);
    check_same(s.img1.w, s.img1.h, s.flow_b->w, s.flow_b->h, f.img1, f.flow_b);
  }
  if (!f.occ.empty()) s.occ = load_mask(f.occ, s.img1, f.img1);
  if (!f.occ_b.empty()) s.occ_b = load_mask(f.occ_b, s.img1, f.img1);
  if (!f.oof.empty()) s.oof = load_mask(f.oof, s.img1, f.img1);
  return s;
}

}  // namespace occ::data

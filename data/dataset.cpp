#include "data/dataset.h"

#include <fmt/format.h>

#include "data/datasets/datasets.h"

namespace occ::data {
namespace fs = std::filesystem;

std::vector<std::string> dataset_kinds() {
  return {"chairs",    "synth",      "sintel-clean", "sintel-final", "kitti2012",
          "kitti2015", "middlebury", "frames",       "video"};
}

namespace {

// "stride=N" or "N" (frames and video take their stride through the split string).
int parse_stride(const std::string& split, int dflt, const fs::path& root) {
  if (split.empty()) return dflt;
  std::string v = split.rfind("stride=", 0) == 0 ? split.substr(7) : split;
  try {
    size_t used = 0;
    int s = std::stoi(v, &used);
    if (used == v.size() && s >= 1) return s;
  } catch (const std::exception&) {
  }
  throw DataError(
      fmt::format("{}: bad split '{}' (expected stride=N with N >= 1)", root.string(), split));
}

}  // namespace

std::unique_ptr<Dataset> open_dataset(const std::string& kind, const fs::path& root,
                                      const std::string& split) {
  return open_dataset(kind, root, split, DatasetOptions{});
}

std::unique_ptr<Dataset> open_dataset(const std::string& kind, const fs::path& root,
                                      const std::string& split, const DatasetOptions& opt) {
  std::unique_ptr<Dataset> ds;
  if (!fs::exists(root)) throw DataError(fmt::format("{}: dataset root not found", root.string()));
  if (kind == "chairs" || kind == "synth")
    ds = open_chairs(root, split, kind);
  else if (kind == "sintel-clean")
    ds = open_sintel(root, "clean", split);
  else if (kind == "sintel-final")
    ds = open_sintel(root, "final", split);
  else if (kind == "kitti2012")
    ds = open_kitti(root, 2012, split);
  else if (kind == "kitti2015")
    ds = open_kitti(root, 2015, split);
  else if (kind == "middlebury")
    ds = open_middlebury(root);
  else if (kind == "frames")
    ds = open_frames(root, parse_stride(split, opt.stride, root));
  else if (kind == "video")
    ds = open_video(root, parse_stride(split, opt.stride, root));
  else
    throw DataError(fmt::format("unknown dataset kind '{}' (known: {})", kind,
                                fmt::join(dataset_kinds(), ", ")));
  if (ds->size() == 0)
    throw DataError(fmt::format("{}: {} split '{}' has no samples", root.string(), kind, split));
  return ds;
}

namespace {

class PairRange : public Dataset {
 public:
  PairRange(std::shared_ptr<const Dataset> d, size_t first, size_t end)
      : d_(std::move(d)), first_(first), n_(end - first) {}
  size_t size() const override { return n_; }
  Sample get(size_t i) const override {
    if (i >= n_) throw DataError(fmt::format("{}: pair {} out of range", d_->name(), i));
    return d_->get(first_ + i);
  }
  std::string name() const override { return d_->name(); }
  bool has_ground_truth() const override { return d_->has_ground_truth(); }

 private:
  std::shared_ptr<const Dataset> d_;
  size_t first_, n_;
};

class FramesOnly : public Dataset {
 public:
  explicit FramesOnly(const Sample& s) {
    s_.name = s.name;
    s_.img1 = s.img1;
    s_.img2 = s.img2;
  }
  size_t size() const override { return 1; }
  Sample get(size_t) const override { return s_; }
  std::string name() const override { return "pair"; }
  bool has_ground_truth() const override { return false; }

 private:
  Sample s_;
};

}  // namespace

std::shared_ptr<const Dataset> frames_only(const Sample& s) {
  return std::make_shared<FramesOnly>(s);
}

std::shared_ptr<const Dataset> pair_range(std::shared_ptr<const Dataset> ds, size_t first,
                                          size_t end, const std::string& what) {
  end = std::min(end, ds->size());
  if (first >= end)
    throw DataError(fmt::format("{}: the range selects no pair (it has {} pairs, numbered 0 to {})",
                                what, ds->size(), ds->size() - 1));
  if (first == 0 && end == ds->size()) return ds;
  return std::make_shared<PairRange>(std::move(ds), first, end);
}

}  // namespace occ::data

// Unlabelled footage: a folder of consecutive frames (sorted by file name) or a video file
// read with OpenCV. Pairs are (i, i + stride) for every i, so a stride > 1 makes the
// motion larger without discarding frames.
#include <fmt/format.h>

#include <list>
#include <mutex>
#include <opencv2/videoio.hpp>

#include "data/datasets/datasets.h"
#include "data/datasets/pair_dataset.h"
#include "data/image_io.h"

namespace occ::data {
namespace fs = std::filesystem;

std::unique_ptr<Dataset> open_frames(const fs::path& root, int stride) {
  if (stride < 1)
    throw DataError(fmt::format("{}: stride must be >= 1, got {}", root.string(), stride));
  if (!fs::is_directory(root))
    throw DataError(fmt::format("{}: frame folder not found", root.string()));
  std::vector<fs::path> frames;
  for (const auto& p : list_files(root))
    if (is_image_file(p)) frames.push_back(p);
  std::vector<PairFiles> files;
  for (size_t i = 0; i + size_t(stride) < frames.size(); ++i) {
    PairFiles f;
    f.name = frames[i].stem().string();
    f.img1 = frames[i];
    f.img2 = frames[i + size_t(stride)];
    files.push_back(std::move(f));
  }
  if (files.empty())
    throw DataError(fmt::format("{}: needs more than {} image(s) for stride {}, found {}",
                                root.string(), stride, stride, frames.size()));
  return std::make_unique<PairDataset>("frames", std::move(files));
}

namespace {

// cv::VideoCapture is neither thread-safe nor reliably seekable, so one capture is read
// forward under a lock (reopened to go back), with the last few frames cached: the
// loader's consecutive pairs then decode each frame once.
class VideoDataset : public Dataset {
 public:
  VideoDataset(fs::path file, int stride) : file_(std::move(file)), stride_(stride) {
    open();
    // CAP_PROP_FRAME_COUNT is an estimate for many containers: count by grabbing.
    while (cap_.grab()) ++frames_;
    open();
    if (frames_ <= size_t(stride_))
      throw DataError(fmt::format("{}: video has {} frame(s), too few for stride {}",
                                  file_.string(), frames_, stride_));
  }
  size_t size() const override { return frames_ - size_t(stride_); }
  std::string name() const override { return "video"; }
  bool has_ground_truth() const override { return false; }
  Sample get(size_t i) const override {
    if (i >= size()) throw DataError(fmt::format("{}: pair {} out of range", file_.string(), i));
    std::lock_guard<std::mutex> lock(mu_);
    Sample s;
    s.name = fmt::format("{}/{:06d}", file_.stem().string(), i);
    s.img1 = frame(i);
    s.img2 = frame(i + size_t(stride_));
    if (s.img1.w != s.img2.w || s.img1.h != s.img2.h)
      throw DataError(
          fmt::format("{}: frames {} and {} differ in size", file_.string(), i, i + stride_));
    return s;
  }

 private:
  void open() const {
    cap_.release();
    if (!cap_.open(file_.string()) || !cap_.isOpened())
      throw DataError(fmt::format("{}: cannot open video", file_.string()));
    next_ = 0;
  }
  Image frame(size_t k) const {
    for (auto& [idx, img] : cache_)
      if (idx == k) return img;
    if (k < next_ || k - next_ > 512) open();
    while (next_ < k) {
      if (!cap_.grab())
        throw DataError(fmt::format("{}: cannot seek to frame {}", file_.string(), k));
      ++next_;
    }
    cv::Mat m;
    if (!cap_.read(m) || m.empty())
      throw DataError(fmt::format("{}: cannot decode frame {}", file_.string(), k));
    ++next_;
    if (m.type() != CV_8UC3)
      throw DataError(fmt::format("{}: frame {} is not 8-bit colour", file_.string(), k));
    check_size(m.cols, m.rows, file_.string());
    cache_.emplace_front(k, image_from_bgr8(m));
    if (cache_.size() > size_t(stride_) + 2) cache_.pop_back();
    return cache_.front().second;
  }

  fs::path file_;
  int stride_;
  size_t frames_ = 0;
  mutable std::mutex mu_;
  mutable cv::VideoCapture cap_;
  mutable size_t next_ = 0;
  mutable std::list<std::pair<size_t, Image>> cache_;
};

}  // namespace

std::unique_ptr<Dataset> open_video(const fs::path& file, int stride) {
  if (stride < 1)
    throw DataError(fmt::format("{}: stride must be >= 1, got {}", file.string(), stride));
  if (!fs::is_regular_file(file))
    throw DataError(fmt::format("{}: video file not found", file.string()));
  return std::make_unique<VideoDataset>(file, stride);
}

}  // namespace occ::data

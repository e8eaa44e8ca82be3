// Writes the small seed corpus in fuzz/corpus/<target>/ (generated, not real data):
//   build-fuzz/fuzz/occflow_make_corpus fuzz/corpus
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  using namespace occ::data;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
    return 2;
  }
  fs::path root = argv[1];
  for (const char* t : {"flo", "kitti_png", "image"}) fs::create_directories(root / t);
  FlowField f(5, 3);
  for (int i = 0; i < 15; ++i) {
    f.u()[i] = 0.5f * i - 3;
    f.v()[i] = 1.25f - 0.1f * i;
    f.valid[i] = i % 4 != 1;
  }
  write_flo(root / "flo" / "small.flo", f);
  write_flo(root / "flo" / "one.flo", FlowField(1, 1));
  write_kitti_flow(root / "kitti_png" / "small.png", f);
  write_kitti_flow(root / "kitti_png" / "one.png", FlowField(1, 1));
  cv::Mat img(6, 7, CV_8UC3);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 7; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 30, y * 40, (x + y) * 15);
  for (const char* name : {"small.png", "small.ppm", "small.jpg", "small.bmp"})
    cv::imwrite((root / "image" / name).string(), img);
  cv::Mat grey(4, 5, CV_8UC1, cv::Scalar(128));
  cv::imwrite((root / "image" / "grey.pgm").string(), grey);
  cv::imwrite((root / "image" / "grey.png").string(), grey);
  return 0;
}

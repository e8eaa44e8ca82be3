// Dataset layouts built in temporary folders (splits, naming schemes, unlabelled footage,
// video) and the errors for broken datasets.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "data/dataset.h"
#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
namespace fs = std::filesystem;

// A frame whose content encodes k, so tests can tell frames apart.
Image frame(int w, int h, int k) {
  Image img(w, h);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        img.at(c, y, x) = float((x * 3 + y * 5 + k * 40 + c * 60) % 256) / 255.f;
  return img;
}

FlowField const_flow(int w, int h, float u, float v) {
  FlowField f(w, h);
  for (int i = 0; i < w * h; ++i) {
    f.u()[i] = u;
    f.v()[i] = v;
  }
  return f;
}

std::string errmsg(auto fn) {
  try {
    fn();
  } catch (const DataError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Chairs, ReleaseLayoutAndTrainValSplit) {
  auto root = occ::testing::temp_dir("chairs");
  fs::create_directories(root / "data");
  for (int i = 1; i <= 5; ++i) {
    auto id = fmt::format("{:05d}", i);
    write_image(root / "data" / (id + "_img1.ppm"), frame(8, 6, i));
    write_image(root / "data" / (id + "_img2.ppm"), frame(8, 6, i + 1));
    write_flo(root / "data" / (id + "_flow.flo"), const_flow(8, 6, float(i), 0));
  }
  std::ofstream(root / "FlyingChairs_train_val.txt") << "1\n2\n1\n1\n2\n";
  auto all = open_dataset("chairs", root);
  EXPECT_EQ(all->size(), 5u);
  auto train = open_dataset("chairs", root, "train");
  auto val = open_dataset("chairs", root, "val");
  ASSERT_EQ(train->size(), 3u);
  ASSERT_EQ(val->size(), 2u);
  EXPECT_EQ(val->get(0).name, "00002");
  EXPECT_EQ(val->get(1).flow->u()[0], 5.f);
  EXPECT_EQ(train->get(2).name, "00004");
  // A list that does not match the samples, an unknown split.
  std::ofstream(root / "FlyingChairs_train_val.txt") << "1\n2\n";
  EXPECT_NE(errmsg([&] { open_dataset("chairs", root, "train"); }).find("2 lines but 5 samples"),
            std::string::npos);
  EXPECT_NE(errmsg([&] { open_dataset("chairs", root, "bogus"); }).find("unknown"),
            std::string::npos);
  // Frames that disagree in size: the error names the offending file.
  write_image(root / "data" / "00003_img2.ppm", frame(9, 6, 0));
  std::string m = errmsg([&] { all->get(2); });
  EXPECT_NE(m.find("00003_img2.ppm"), std::string::npos) << m;
  EXPECT_NE(m.find("does not match"), std::string::npos) << m;
  write_flo(root / "data" / "00004_flow.flo", const_flow(8, 5, 0, 0));
  m = errmsg([&] { all->get(3); });
  EXPECT_NE(m.find("00004_flow.flo"), std::string::npos) << m;
}

TEST(Chairs, MmflowTestdataNamings) {
  OCCFLOW_REQUIRE_DATA("mmflow_testdata");
  auto ds = open_dataset("chairs", occ::testing::shared_data_dir() / "mmflow_testdata");
  ASSERT_EQ(ds->size(), 2u);
  Sample occ_style = ds->get(0), chairs = ds->get(1);
  EXPECT_EQ(occ_style.name, "0000000");
  EXPECT_EQ(chairs.name, "00001");
  for (const Sample* s : {&occ_style, &chairs}) {
    EXPECT_EQ(s->img1.w, 50);
    EXPECT_EQ(s->img1.h, 50);
    ASSERT_TRUE(s->flow);
    EXPECT_EQ(s->flow->count_valid(), 2500u);
  }
  ASSERT_TRUE(occ_style.flow_b && occ_style.occ && occ_style.occ_b);
  EXPECT_GT(occ_style.occ->count(), 0u);
  EXPECT_FALSE(chairs.flow_b.has_value());
}

TEST(Sintel, TestSplitHasNoGroundTruth) {
  auto root = occ::testing::temp_dir("sintel");
  for (const char* scene : {"ambush_1", "cave_3"}) {
    fs::create_directories(root / "test" / "final" / scene);
    for (int k = 1; k <= 3; ++k)
      write_image(root / "test" / "final" / scene / fmt::format("frame_{:04d}.png", k),
                  frame(6, 4, k));
  }
  auto ds = open_dataset("sintel-final", root, "test");
  ASSERT_EQ(ds->size(), 4u);  // 2 consecutive pairs per scene
  EXPECT_FALSE(ds->has_ground_truth());
  EXPECT_EQ(ds->get(2).name, "cave_3/frame_0001");
  EXPECT_FALSE(ds->get(0).flow.has_value());
  EXPECT_THROW(open_dataset("sintel-clean", root, "test"), DataError);  // no clean pass
  // Training split: a missing ground-truth file is named.
  fs::create_directories(root / "training" / "clean" / "alley_9");
  write_image(root / "training" / "clean" / "alley_9" / "frame_0001.png", frame(6, 4, 0));
  write_image(root / "training" / "clean" / "alley_9" / "frame_0002.png", frame(6, 4, 1));
  EXPECT_NE(errmsg([&] { open_dataset("sintel-clean", root); }).find("frame_0001.flo"),
            std::string::npos);
}

TEST(Kitti, MultiviewPairsAreUnlabelledAndSkipEvalFrames) {
  auto root = occ::testing::temp_dir("kittimv");
  fs::create_directories(root / "training" / "image_2");
  fs::create_directories(root / "testing" / "image_2");
  fs::create_directories(root / "training" / "flow_occ");
  for (int k = 7; k <= 13; ++k) {
    write_image(root / "training" / "image_2" / fmt::format("000000_{:02d}.png", k),
                frame(6, 4, k));
    write_image(root / "testing" / "image_2" / fmt::format("000005_{:02d}.png", k), frame(6, 4, k));
  }
  write_kitti_flow(root / "training" / "flow_occ" / "000000_10.png", const_flow(6, 4, 1.5f, -2.f));
  auto mv = open_dataset("kitti2015", root, "multiview");
  // training: pairs (7,8) (8,9) (12,13); testing: all 6 pairs.
  ASSERT_EQ(mv->size(), 9u);
  EXPECT_FALSE(mv->has_ground_truth());
  EXPECT_EQ(mv->get(2).name, "training/000000_12");
  auto tr = open_dataset("kitti2015", root, "training");
  ASSERT_EQ(tr->size(), 1u);
  Sample s = tr->get(0);
  ASSERT_TRUE(s.flow);
  EXPECT_FLOAT_EQ(s.flow->v()[3], -2.f);
  EXPECT_FALSE(s.occ.has_value());  // no flow_noc, so no occlusion mask
  auto te = open_dataset("kitti2015", root, "testing");
  EXPECT_EQ(te->size(), 1u);
  EXPECT_FALSE(te->get(0).flow.has_value());
  EXPECT_THROW(open_dataset("kitti2012", root, "training"), DataError);  // no colored_0
}

TEST(Kitti, OcclusionMaskFromOccAndNoc) {
  OCCFLOW_REQUIRE_DATA("kitti2015/training/flow_noc");
  auto ds = open_dataset("kitti2015", occ::testing::shared_data_dir() / "kitti2015", "training");
  Sample s = ds->get(0);
  FlowField noc = read_kitti_flow(occ::testing::shared_data_dir() /
                                  "kitti2015/training/flow_noc/000010_10.png");
  ASSERT_TRUE(s.occ);
  EXPECT_EQ(s.flow->count_valid(), noc.count_valid() + s.occ->count());
}

TEST(Frames, FolderPairsWithStride) {
  auto root = occ::testing::temp_dir("frames");
  for (int k = 0; k < 5; ++k) write_image(root / fmt::format("img{:03d}.png", k), frame(7, 5, k));
  std::ofstream(root / "notes.txt") << "not an image";
  auto ds = open_dataset("frames", root);
  ASSERT_EQ(ds->size(), 4u);
  auto s2 = open_dataset("frames", root, "stride=2");
  ASSERT_EQ(s2->size(), 3u);
  Sample s = s2->get(1);
  EXPECT_EQ(s.name, "img001");
  Image f3 = read_image(root / "img003.png");
  EXPECT_EQ(s.img2.data, f3.data);
  EXPECT_THROW(open_dataset("frames", root, "stride=9"), DataError);
  EXPECT_THROW(open_dataset("frames", root, "stride=x"), DataError);
}

TEST(Video, ConsecutivePairsFromAnMjpgFile) {
  auto root = occ::testing::temp_dir("video");
  auto file = root / "clip.avi";
  const int n = 6;
  {
    cv::VideoWriter vw(file.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                       cv::Size(32, 24));
    ASSERT_TRUE(vw.isOpened());
    // Flat frames of distinct grey levels survive JPEG almost exactly.
    for (int k = 0; k < n; ++k) vw.write(cv::Mat(24, 32, CV_8UC3, cv::Scalar::all(20 + 40 * k)));
  }
  auto ds = open_dataset("video", file);
  ASSERT_EQ(ds->size(), size_t(n - 1));
  auto level = [](const Image& img) { return img.at(0, 12, 16) * 255.f; };
  for (size_t i : {3, 0, 4, 1}) {  // out of order: forces re-opening the capture
    Sample s = ds->get(i);
    EXPECT_EQ(s.img1.w, 32);
    EXPECT_NEAR(level(s.img1), 20 + 40 * i, 3.0);
    EXPECT_NEAR(level(s.img2), 20 + 40 * (i + 1), 3.0);
  }
  auto st = open_dataset("video", file, "3");
  ASSERT_EQ(st->size(), size_t(n - 3));
  EXPECT_NEAR(level(st->get(2).img2), 20 + 40 * 5, 3.0);
  EXPECT_THROW(st->get(3), DataError);
  std::ofstream(root / "bad.avi") << "garbage";
  EXPECT_THROW(open_dataset("video", root / "bad.avi"), DataError);
}

TEST(OpenDataset, UnknownKindAndMissingRoot) {
  EXPECT_NE(errmsg([] { open_dataset("imagenet", "/tmp"); }).find("unknown dataset kind"),
            std::string::npos);
  EXPECT_NE(errmsg([] { open_dataset("chairs", "/nonexistent/x"); }).find("/nonexistent/x"),
            std::string::npos);
  auto empty = occ::testing::temp_dir("empty");
  EXPECT_NE(errmsg([&] { open_dataset("middlebury", empty); }).find("no Middlebury"),
            std::string::npos);
}

}  // namespace

// The renderer on the real ground truths of ../shared/data, the normalisation, the error
// map, the legend and the panel.
#include "viz/render.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "data/flo_io.h"
#include "data/types.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"

namespace occ {
namespace {

namespace fs = std::filesystem;

// Every invalid pixel black, valid moving pixels coloured (not black); returns the counts.
void check_render(const data::FlowField& f, const cv::Mat& img) {
  ASSERT_EQ(img.cols, f.w);
  ASSERT_EQ(img.rows, f.h);
  ASSERT_EQ(img.type(), CV_8UC3);
  size_t invalid_black = 0, invalid = 0, valid_black = 0;
  for (int y = 0; y < f.h; ++y)
    for (int x = 0; x < f.w; ++x) {
      cv::Vec3b c = img.at<cv::Vec3b>(y, x);
      bool black = c[0] == 0 && c[1] == 0 && c[2] == 0;
      if (!f.valid[size_t(y) * f.w + x]) {
        ++invalid;
        invalid_black += black;
      } else {
        valid_black += black;
      }
    }
  EXPECT_EQ(invalid_black, invalid);
  EXPECT_EQ(valid_black, 0u) << "a valid pixel came out black";
}

struct Gt {
  const char* sub;
  int w, h;
  bool sparse;
};

class RealGroundTruth : public ::testing::TestWithParam<Gt> {};

TEST_P(RealGroundTruth, RendersWithSensibleSizeAndBlackInvalidPixels) {
  const Gt& gt = GetParam();
  OCCFLOW_REQUIRE_DATA(gt.sub);
  data::FlowField f = viz::read_flow_file(testing::shared_data_dir() / gt.sub);
  EXPECT_EQ(f.w, gt.w);
  EXPECT_EQ(f.h, gt.h);
  size_t nvalid = f.count_valid(), np = size_t(f.w) * f.h;
  if (gt.sparse) {
    EXPECT_LT(nvalid, np * 3 / 4);  // KITTI: LiDAR-sparse ground truth
    EXPECT_GT(nvalid, np / 10);
  }
  for (bool robust : {false, true}) {
    float m = viz::auto_max_flow(f, robust);
    EXPECT_GT(m, 0.5f);
    EXPECT_LT(m, 1000.0f);
    cv::Mat img = viz::colorize(testing::context(), f, m);
    check_render(f, img);
    if (!robust) {  // max normalisation: nothing dimmed, so some pixel is fully saturated
      int sat = 0;
      for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) {
          cv::Vec3b c = img.at<cv::Vec3b>(y, x);
          sat = std::max(sat, 255 - std::min({int(c[0]), int(c[1]), int(c[2])}));
        }
      EXPECT_GT(sat, 200);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    SharedData, RealGroundTruth,
    ::testing::Values(Gt{"middlebury/RubberWhale/flow10.flo", 584, 388, false},
                      Gt{"middlebury/Dimetrodon/flow10.flo", 584, 388, false},
                      Gt{"sintel/training/flow/alley_1/frame_0002.flo", 1024, 436, false},
                      Gt{"kitti2015/training/flow_occ/000010_10.png", 1242, 375, true},
                      Gt{"kitti2012/training/flow_noc/000045_10.png", 1241, 376, true},
                      Gt{"flyingchairs/0000000-gt.flo", 512, 384, false}),
    [](const auto& info) {
      std::string s = info.param.sub;
      std::string out;
      for (char c : s.substr(0, s.find('/')) + "_" + std::to_string(info.index))
        out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
      return out;
    });

TEST(Render, AutoMaxFlowIsTheLargestOrAPercentileOfValidMagnitudes) {
  data::FlowField f(10, 10);
  for (int i = 0; i < 100; ++i) {
    f.u()[i] = float(i + 1);  // magnitudes 1..100
    f.v()[i] = 0;
  }
  f.valid[99] = 0;  // 100 is invalid: the largest valid is 99
  EXPECT_NEAR(viz::auto_max_flow(f), 99.0 * (1 + 1e-4), 1e-3);
  // 99 valid magnitudes 1..99; nearest rank floor(0.5 * 98) = 49 -> 50.
  EXPECT_NEAR(viz::auto_max_flow(f, true, 50.0), 50.0 * (1 + 1e-4), 1e-3);
  f.u()[5] = 1e10f;  // an unknown value that slipped through as "valid" is ignored
  EXPECT_NEAR(viz::auto_max_flow(f), 99.0 * (1 + 1e-4), 1e-3);
  data::FlowField zero(4, 4);
  EXPECT_EQ(viz::auto_max_flow(zero), 1.0f);
}

TEST(Render, EpeMapIsLogBinnedAndBlackWhereGroundTruthIsInvalid) {
  EXPECT_EQ(viz::epe_colour(0.0), (std::array<uint8_t, 3>{49, 54, 149}));
  EXPECT_EQ(viz::epe_colour(0.2), (std::array<uint8_t, 3>{69, 117, 180}));
  EXPECT_EQ(viz::epe_colour(2.9), (std::array<uint8_t, 3>{224, 243, 248}));
  EXPECT_EQ(viz::epe_colour(3.0), (std::array<uint8_t, 3>{254, 224, 144}));
  EXPECT_EQ(viz::epe_colour(1000.0), (std::array<uint8_t, 3>{165, 0, 38}));
  data::FlowField gt(3, 1), est(3, 1);
  gt.valid[2] = 0;
  est.u()[1] = 100;
  cv::Mat m = viz::epe_map(est, gt);
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0), cv::Vec3b(149, 54, 49));  // BGR
  EXPECT_EQ(m.at<cv::Vec3b>(0, 1), cv::Vec3b(38, 0, 165));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 2), cv::Vec3b(0, 0, 0));
}

TEST(Render, LegendDiscIsColouredByTheSameCoding) {
  cv::Mat img(200, 300, CV_8UC3, cv::Scalar(0, 0, 0));
  viz::add_legend(testing::context(), img, 5.0f);
  // size = 40 px at the bottom right with a margin of 3: the disc centre is white (zero
  // flow), its right edge red-dominant, its left edge blue-cyan.
  int size = 40, margin = 3, x0 = 300 - size - margin, y0 = 200 - size - margin;
  cv::Vec3b centre = img.at<cv::Vec3b>(y0 + 20, x0 + 20);
  EXPECT_GT(std::min({centre[0], centre[1], centre[2]}), 200);
  cv::Vec3b right = img.at<cv::Vec3b>(y0 + 20, x0 + size - 3);
  EXPECT_GT(right[2], 200);
  EXPECT_LT(right[1], 100);
  cv::Vec3b left = img.at<cv::Vec3b>(y0 + 20, x0 + 2);
  EXPECT_GT(left[0], 200);
  EXPECT_LT(left[2], 100);
  EXPECT_EQ(img.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 0));  // outside the inset untouched
}

TEST(Render, PanelPutsTilesSideBySide) {
  cv::Mat a(30, 40, CV_8UC3, cv::Scalar(1, 2, 3)), b(30, 40, CV_8UC3, cv::Scalar(4, 5, 6));
  cv::Mat p = viz::panel({{"a", a}, {"b", b}, {"c", a}});
  EXPECT_EQ(p.cols, 3 * 40 + 2 * 4);
  EXPECT_EQ(p.rows, 30);
  EXPECT_EQ(p.at<cv::Vec3b>(29, 44 + 39), cv::Vec3b(4, 5, 6));
  EXPECT_THROW(viz::panel({{"a", a}, {"small", cv::Mat(10, 10, CV_8UC3)}}), std::invalid_argument);
}

TEST(Render, ArrowsAreDrawnOnlyFromValidPixels) {
  data::FlowField f(64, 64);
  for (size_t i = 0; i < f.valid.size(); ++i) {
    f.u()[i] = 6;
    f.valid[i] = i < 32 * 64 ? 1 : 0;  // top half valid
  }
  cv::Mat img(64, 64, CV_8UC3, cv::Scalar(128, 128, 128));
  viz::draw_arrows(img, f, 16);
  int top = 0, bottom = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      if (img.at<cv::Vec3b>(y, x) != cv::Vec3b(128, 128, 128)) (y < 30 ? top : bottom)++;
  EXPECT_GT(top, 20);
  EXPECT_EQ(bottom, 0);
}

TEST(Render, UnknownFlowFormatIsAClearError) {
  fs::path d = testing::temp_dir("viz-format");
  try {
    viz::read_flow_file(d / "flow.txt");
    FAIL() << "no exception";
  } catch (const data::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("flow.txt"), std::string::npos);
  }
  EXPECT_THROW(viz::read_flow_file(d / "missing.flo"), data::DataError);
}

}  // namespace
}  // namespace occ

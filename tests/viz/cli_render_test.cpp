// `occflow render` end to end: the built binary (OCCFLOW_BINARY under ctest) on files the
// test writes; bad inputs give a clear message and a non-zero exit.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"

namespace occ {
namespace {

namespace fs = std::filesystem;

struct Result {
  int code;
  std::string out;
};

// A shell-quoted path.
std::string q(const fs::path& p) {
  return fmt::format("'{}'", p.string());
}

Result run_cli(const std::string& args, const fs::path& dir) {
  const std::string bin = testing::occflow_binary();
  fs::path log = dir / "cli.log";
  std::string cmd = fmt::format("{} render {} > {} 2>&1", q(bin), args, q(log));
  int st = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = testing::temp_dir("render-cli");
    data::FlowField f(96, 64);
    for (int y = 0; y < f.h; ++y)
      for (int x = 0; x < f.w; ++x) {
        size_t i = size_t(y) * f.w + x;
        f.u()[i] = 0.1f * (x - 48);
        f.v()[i] = 0.1f * (y - 32);
        f.valid[i] = x < 90;  // written as unknown (1e10)
      }
    data::write_flo(dir / "flow.flo", f);
    data::Image img(96, 64);
    for (auto& v : img.data) v = 0.5f;
    data::write_image(dir / "frame.png", img);
    data::write_mask(dir / "occ.png", data::Mask(96, 64, 0));
  }
  fs::path dir;
};

TEST_F(RenderCli, WritesAPngOfTheFlowSize) {
  Result r =
      run_cli(q(dir / "flow.flo") + " -o " + q(dir / "out.png") + " --legend --arrows 12", dir);
  ASSERT_EQ(r.code, 0) << r.out;
  cv::Mat m = cv::imread((dir / "out.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.cols, 96);
  EXPECT_EQ(m.rows, 64);
  EXPECT_EQ(m.at<cv::Vec3b>(5, 93), cv::Vec3b(0, 0, 0));  // unknown -> black
  EXPECT_NE(r.out.find("max_flow"), std::string::npos) << r.out;
}

TEST_F(RenderCli, GroundTruthGivesEpeZeroAndAFullPanel) {
  Result r = run_cli(q(dir / "flow.flo") + " -o " + q(dir / "out.png") + " --gt " +
                         q(dir / "flow.flo") + " --panel " + q(dir / "frame.png") + " --occ " +
                         q(dir / "occ.png") + " --robust --percentile 90",
                     dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("EPE 0.0000 px"), std::string::npos) << r.out;
  cv::Mat e = cv::imread((dir / "out_epe.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(e.empty());
  EXPECT_EQ(e.cols, 96);
  cv::Mat p = cv::imread((dir / "out_panel.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(p.empty());
  EXPECT_EQ(p.cols, 5 * 96 + 4 * 4);  // frame, flow, gt, error, occlusion
  EXPECT_EQ(p.rows, 64);
}

TEST_F(RenderCli, ZeroFlowEpeAgainstSintelMatchesTheDataReadme) {
  OCCFLOW_REQUIRE_DATA("sintel/training/flow/alley_1/frame_0002.flo");
  data::write_flo(dir / "zero.flo", data::FlowField(1024, 436));
  fs::path gt = testing::shared_data_dir() / "sintel/training/flow/alley_1/frame_0002.flo";
  Result r = run_cli(q(dir / "zero.flo") + " -o " + q(dir / "z.png") + " --gt " + q(gt), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("EPE 2.9831 px over 446464"), std::string::npos) << r.out;
}

TEST_F(RenderCli, KittiPngInput) {
  data::FlowField f(40, 30);
  for (size_t i = 0; i < f.valid.size(); ++i) {
    f.u()[i] = 3;
    f.valid[i] = i % 3 == 0;
  }
  data::write_kitti_flow(dir / "k.png", f);  // 16-bit, the valid flag in the third channel
  Result r = run_cli(q(dir / "k.png") + " -o " + q(dir / "k_out.png"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  cv::Mat m = cv::imread((dir / "k_out.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(m.cols, 40);
  EXPECT_EQ(m.at<cv::Vec3b>(0, 1), cv::Vec3b(0, 0, 0));  // invalid
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0)[2], 255);              // valid, right: red region
  EXPECT_NE(r.out.find("400 of 1200 pixels valid"), std::string::npos) << r.out;
}

TEST_F(RenderCli, MissingOrCorruptInputIsAClearError) {
  Result r = run_cli(q(dir / "nope.flo") + " -o " + q(dir / "x.png"), dir);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("nope.flo"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "x.png"));

  {
    std::ofstream bad(dir / "bad.flo", std::ios::binary);
    bad << "this is not a flow file at all";
  }
  r = run_cli(q(dir / "bad.flo") + " -o " + q(dir / "x.png"), dir);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("bad.flo"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "x.png"));

  r = run_cli(q(dir / "frame.png") + " -o " + q(dir / "x.png"), dir);
  EXPECT_NE(r.code, 0);  // an 8-bit image is not a KITTI flow PNG
  EXPECT_NE(r.out.find("KITTI"), std::string::npos) << r.out;

  r = run_cli(
      q(dir / "flow.flo") + " -o " + q(dir / "x.png") + " --gt " + q(dir / "missing_gt.flo"), dir);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("missing_gt.flo"), std::string::npos) << r.out;

  r = run_cli(q(dir / "flow.flo") + " -o " + q(dir / "x.png") + " --max-flow -3", dir);
  EXPECT_NE(r.code, 0);
}

}  // namespace
}  // namespace occ

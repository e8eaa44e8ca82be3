// The losses on real pairs (SPEC §4, §5): with the ground-truth flow as the prediction the
// photometric and census terms are far lower than with zero flow; the boundary dilated
// warp from a raw frame beats the plain warp for pixels whose flow leaves the crop.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "data/dataset.h"
#include "data/flo_io.h"
#include "data/image_io.h"
#include "engine/nn/nn.h"
#include "engine/runtime/context.h"
#include "loss/bdw.h"
#include "loss/census.h"
#include "loss/photometric.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"

namespace occ {
namespace {

Context& ctx() {
  return occ::testing::context();
}

std::vector<float> crop(const std::vector<float>& chw, int c, int h, int w, int y0, int x0, int ch,
                        int cw) {
  std::vector<float> out(size_t(c) * ch * cw);
  for (int k = 0; k < c; ++k)
    for (int y = 0; y < ch; ++y)
      for (int x = 0; x < cw; ++x)
        out[(size_t(k) * ch + y) * cw + x] = chw[(size_t(k) * h + y0 + y) * w + x0 + x];
  return out;
}

struct Losses {
  float photo, census;
};

// One direction (N = 1 doubled: both halves hold the same forward pair) through the graph:
// I1 against I2 warped by `flow`, from the raw frame at p0 (bdw) or from the crop.
Losses run(const std::vector<float>& i1, const std::vector<float>& i2_src, int sh, int sw,
           const std::vector<float>& flow, int h, int w, float p0x, float p0y, bool bdw) {
  Graph g(ctx());
  Value first = g.input("first", {2, 3, h, w});
  Value src = g.input("src", {2, 3, sh, sw});
  Value f = g.input("flow", {2, 2, h, w});
  Value p0 = g.input("p0", {2, 2, 1, 1});
  Value warped, valid;
  if (bdw) {
    auto r = loss::bdw(g, src, f, p0);
    warped = r.warped;
    valid = r.valid;
  } else {
    warped = nn::warp(g, src, f);
  }
  g.keep(loss::photometric(g, first, warped, valid, Value{}, 1), "photo");
  g.keep(loss::census(g, first, warped, valid, Value{}, 1), "census");
  g.compile();
  auto twice = [](const std::vector<float>& v) {
    std::vector<float> o(v);
    o.insert(o.end(), v.begin(), v.end());
    return o;
  };
  g.upload("first", twice(i1));
  g.upload("src", twice(i2_src));
  g.upload("flow", twice(flow));
  g.upload("p0", {p0x, p0y, p0x, p0y});
  g.run();
  return {g.read("photo")[0], g.read("census")[0]};
}

void check_pair(const std::string& scene, const std::filesystem::path& a,
                const std::filesystem::path& b, const std::filesystem::path& flo) {
  data::Image i1 = data::read_image(a), i2 = data::read_image(b);
  data::FlowField gt = data::read_flo(flo);
  for (auto& v : gt.data)
    if (!std::isfinite(v) || std::abs(v) > 1e9) v = 0;
  // A crop 32 px inside the frame, so BDW has a raw margin.
  const int m = 32, h = (i1.h - 2 * m) / 8 * 8, w = (i1.w - 2 * m) / 8 * 8;
  auto c1 = crop(i1.data, 3, i1.h, i1.w, m, m, h, w), c2 = crop(i2.data, 3, i2.h, i2.w, m, m, h, w);
  auto fg = crop(gt.data, 2, gt.h, gt.w, m, m, h, w);
  std::vector<float> zero(fg.size(), 0.0f);
  Losses with_gt = run(c1, c2, h, w, fg, h, w, 0, 0, false);
  Losses with_zero = run(c1, c2, h, w, zero, h, w, 0, 0, false);
  // psi(x) = (|x| + 0.01)^0.4 has a floor of psi(0) = 0.158 per direction, so compare
  // what lies above the floor (2 directions here): the ground truth must remove most of it.
  const double floor = 2 * std::pow(0.01, 0.4);
  EXPECT_LT(with_gt.photo - floor, 0.6 * (with_zero.photo - floor)) << scene;
  EXPECT_LT(with_gt.census, 0.7 * with_zero.census) << scene;
  std::printf("%s: photo gt %.4f zero %.4f; census gt %.4f zero %.4f\n", scene.c_str(),
              with_gt.photo, with_zero.photo, with_gt.census, with_zero.census);
  // BDW from the raw frame: pixels whose flow leaves the crop still find content.
  Losses bdw = run(c1, i2.data, i2.h, i2.w, fg, h, w, float(m), float(m), true);
  EXPECT_LT(bdw.photo, with_gt.photo) << scene;
  ::testing::Test::RecordProperty(scene + "_photo_gt_zero_bdw",
                                  std::to_string(with_gt.photo) + " " +
                                      std::to_string(with_zero.photo) + " " +
                                      std::to_string(bdw.photo));
}

TEST(LossOnRealPairs, GroundTruthBeatsZeroFlowRubberWhale) {
  OCCFLOW_REQUIRE_DATA("middlebury/RubberWhale");
  auto d = testing::shared_data_dir() / "middlebury/RubberWhale";
  check_pair("RubberWhale", d / "frame10.png", d / "frame11.png", d / "flow10.flo");
}

TEST(LossOnRealPairs, GroundTruthBeatsZeroFlowSintel) {
  OCCFLOW_REQUIRE_DATA("sintel/training/clean/alley_1");
  auto d = testing::shared_data_dir() / "sintel/training";
  check_pair("alley_1", d / "clean/alley_1/frame_0002.png", d / "clean/alley_1/frame_0003.png",
             d / "flow/alley_1/frame_0002.flo");
}

}  // namespace
}  // namespace occ

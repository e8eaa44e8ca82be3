// Reads every benchmark sample in ../shared/data and checks it against the figures in its
// README: sizes, valid counts, zero-flow EPE to 4 decimals, and that warping frame 2 back
// with the ground truth brings it close to frame 1 (grey MAE over valid, in-frame,
// non-occluded pixels).
#include <gtest/gtest.h>

#include <cmath>

#include "data/dataset.h"
#include "data/flow_ops.h"
#include "data/image_io.h"
#include "data/metrics.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
namespace fs = std::filesystem;

struct Photo {
  double gt, zero;
};

// Grey MAE of frame 1 vs frame 2 warped by the GT over valid, non-occluded pixels whose
// warp lands in the frame, and vs frame 2 itself (zero flow: every pixel lands in frame).
// quantize: round the warped frame to 8 bits, as the README's figures were made.
Photo photometric(const Sample& s, bool quantize) {
  const FlowField& f = *s.flow;
  Mask vis(f.w, f.h), w = in_frame_mask(f);
  for (size_t i = 0; i < w.data.size(); ++i) {
    vis.data[i] = f.valid[i] && !(s.occ && s.occ->data[i]);
    w.data[i] = w.data[i] && vis.data[i];
  }
  Image warped = warp_image(s.img2, f);
  if (quantize) warped = image_from_bgr8(image_to_bgr8(warped));
  return {grey_mae(s.img1, warped, w), grey_mae(s.img1, s.img2, vis)};
}

struct Expect {
  const char* kind;
  const char* sub;
  const char* sample;
  int w, h;
  double zero_epe;
  double mae_gt, mae_zero;  // README figures (one decimal); < 0 = not given
};

class SharedData : public ::testing::TestWithParam<Expect> {};

TEST_P(SharedData, MatchesReadmeFigures) {
  const Expect e = GetParam();
  OCCFLOW_REQUIRE_DATA(e.sub);
  auto ds = open_dataset(e.kind, occ::testing::shared_data_dir() / e.sub);
  ASSERT_GE(ds->size(), 1u);
  EXPECT_TRUE(ds->has_ground_truth());
  Sample s;
  bool found = false;
  for (size_t i = 0; i < ds->size(); ++i)
    if (ds->get(i).name == e.sample) {
      s = ds->get(i);
      found = true;
    }
  ASSERT_TRUE(found) << e.sample << " not in " << ds->name();
  EXPECT_EQ(s.img1.w, e.w);
  EXPECT_EQ(s.img1.h, e.h);
  EXPECT_EQ(s.img2.w, e.w);
  ASSERT_TRUE(s.flow.has_value());
  EXPECT_EQ(s.flow->w, e.w);
  EXPECT_EQ(s.flow->h, e.h);
  const size_t nv = s.flow->count_valid();
  EXPECT_GT(nv, size_t(0.2 * e.w * e.h));
  auto z = zero_flow_metrics(*s.flow, s.occ ? &*s.occ : nullptr);
  EXPECT_EQ(z.n_valid, nv);
  EXPECT_NEAR(z.epe, e.zero_epe, 5e-5) << e.sample;
  Photo p = photometric(s, true), pf = photometric(s, false);
  std::printf(
      "%s %s: %dx%d valid %zu occ %zu zeroEPE %.4f  MAE gt %.3f (float warp %.3f) zero %.3f\n",
      e.kind, e.sample, s.img1.w, s.img1.h, nv, s.occ ? s.occ->count() : 0, z.epe, p.gt, pf.gt,
      p.zero);
  if (e.mae_gt >= 0) {
    // The README gives one decimal: the value must round to it.
    EXPECT_LT(std::fabs(p.gt - e.mae_gt), 0.05) << e.sample;
    EXPECT_LT(std::fabs(p.zero - e.mae_zero), 0.05) << e.sample;
  }
  // 8-bit rounding of the warped frame only moves the figure by hundredths.
  EXPECT_NEAR(pf.gt, p.gt, 0.04);
  EXPECT_LT(pf.gt, 0.5 * pf.zero);
}

INSTANTIATE_TEST_SUITE_P(
    Readme, SharedData,
    ::testing::Values(
        Expect{"middlebury", "middlebury", "RubberWhale", 584, 388, 1.2560, 1.2, 5.6},
        Expect{"middlebury", "middlebury", "Dimetrodon", 584, 388, 2.0580, 1.4, 5.6},
        Expect{"sintel-clean", "sintel", "alley_1/frame_0002", 1024, 436, 2.9831, 1.9, 9.4},
        Expect{"sintel-final", "sintel", "alley_1/frame_0002", 1024, 436, 2.9831, -1, -1},
        Expect{"kitti2015", "kitti2015", "000010", 1242, 375, 9.0285, 6.5, 17.6},
        Expect{"kitti2012", "kitti2012", "000045", 1241, 376, 10.6539, -1, -1},
        Expect{"chairs", "flyingchairs", "0000000", 512, 384, 6.0530, 9.3, 19.7}),
    [](const auto& info) {
      std::string n = std::string(info.param.kind) + "_" + info.param.sample;
      for (auto& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

}  // namespace

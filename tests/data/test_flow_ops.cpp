// The CPU sampling / warping / metrics references against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>

#include "data/flow_ops.h"
#include "data/metrics.h"

namespace {
using namespace occ::data;

TEST(Bilinear, BlendAndZeroPadding) {
  // 3 x 2 plane: 1 2 3 / 4 5 6
  const float X[6] = {1, 2, 3, 4, 5, 6};
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 0, 0), 1);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 2, 1), 6);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 0.5f, 0.5f), 3);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 1.25f, 0), 2.25f);
  // Half a pixel beyond the right edge: the outside neighbour counts 0.
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 2.5f, 0), 1.5f);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, -0.5f, 1), 2.f);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, -1.f, 0), 0.f);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, 0, 2.f), 0.f);
  EXPECT_FLOAT_EQ(sample_bilinear(X, 3, 2, NAN, 0), 0.f);
}

TEST(Warp, IntegerShiftMovesPixels) {
  Image img(8, 5);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = float(i % 97) / 97.f;
  FlowField f(8, 5);
  for (int i = 0; i < 40; ++i) {
    f.u()[i] = 2;
    f.v()[i] = -1;
  }
  Image w = warp_image(img, f);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 8; ++x) {
        bool in = x + 2 < 8 && y - 1 >= 0;
        EXPECT_FLOAT_EQ(w.at(c, y, x), in ? img.at(c, y - 1, x + 2) : 0.f);
      }
  Mask m = in_frame_mask(f);
  EXPECT_EQ(m.count(), size_t(6 * 4));
}

TEST(Flip, NegatesTheMatchingComponent) {
  FlowField f(3, 2);
  for (int i = 0; i < 6; ++i) {
    f.u()[i] = float(i);
    f.v()[i] = float(10 + i);
  }
  f.valid[0] = 0;
  FlowField h = f;
  flip_flow(h, true);
  EXPECT_EQ(h.u()[0], -2.f);
  EXPECT_EQ(h.v()[0], 12.f);
  EXPECT_EQ(h.valid[2], 0);
  FlowField v = f;
  flip_flow(v, false);
  EXPECT_EQ(v.u()[0], 3.f);
  EXPECT_EQ(v.v()[0], -13.f);
  EXPECT_EQ(v.valid[3], 0);
}

TEST(Metrics, EpeAndFlAll) {
  FlowField gt(4, 1), est(4, 1);
  // errors: 0, 5 (gt 3,4 -> est 0), 4 (> 3 px but gt |V| = 100 -> 4 % < 5 %), invalid
  gt.u()[1] = 3;
  gt.v()[1] = 4;
  gt.u()[2] = 100;
  est.u()[2] = 104;
  gt.valid[3] = 0;
  est.u()[3] = 1000;
  Mask occ(4, 1);
  occ.data[1] = 1;
  FlowMetrics m = evaluate_flow(est, gt, &occ);
  EXPECT_EQ(m.n_valid, 3u);
  EXPECT_DOUBLE_EQ(m.epe, 3.0);
  EXPECT_DOUBLE_EQ(m.epe_occ, 5.0);
  EXPECT_DOUBLE_EQ(m.epe_noc, 2.0);
  EXPECT_DOUBLE_EQ(m.fl_all, 100.0 / 3);
  FlowMetrics z = zero_flow_metrics(gt);
  EXPECT_DOUBLE_EQ(z.epe, 35.0);
  EXPECT_DOUBLE_EQ(z.fl_all, 200.0 / 3);
  EXPECT_FALSE(m.has_oof);
  EXPECT_EQ(m.n_oof, 0u);
}

TEST(Metrics, OutOfFrameSplitsTheOccludedPixels) {
  // errors 1, 2, 4, 8, 16 (u only) and an invalid pixel; occluded: 2, 4, 8 and the invalid
  // one; out of frame: 4, 8 (occluded) and 16 (not occluded: counted in oof and noc).
  FlowField gt(6, 1), est(6, 1);
  const float err[6] = {1, 2, 4, 8, 16, 100};
  for (int i = 0; i < 6; ++i) est.u()[i] = err[i];
  gt.valid[5] = 0;
  Mask occ(6, 1), oof(6, 1);
  for (int i : {1, 2, 3, 5}) occ.data[i] = 1;
  for (int i : {2, 3, 4, 5}) oof.data[i] = 1;
  FlowMetrics m = evaluate_flow(est, gt, &occ, &oof);
  EXPECT_TRUE(m.has_occ);
  EXPECT_TRUE(m.has_oof);
  EXPECT_EQ(m.n_valid, 5u);
  EXPECT_EQ(m.n_occ, 3u);
  EXPECT_EQ(m.n_oof, 3u);
  EXPECT_EQ(m.n_occ_in, 1u);
  EXPECT_DOUBLE_EQ(m.epe_occ, 14.0 / 3);
  EXPECT_DOUBLE_EQ(m.epe_oof, 28.0 / 3);
  EXPECT_DOUBLE_EQ(m.epe_occ_in, 2.0);
  EXPECT_DOUBLE_EQ(m.epe_noc, 17.0 / 2);
  // Without the occlusion mask the out-of-frame figure stands alone.
  FlowMetrics o = evaluate_flow(est, gt, nullptr, &oof);
  EXPECT_FALSE(o.has_occ);
  EXPECT_DOUBLE_EQ(o.epe_oof, 28.0 / 3);
  EXPECT_EQ(o.n_occ_in, 0u);
  // Sums over several fields are pixel-weighted, as for the other classes.
  MetricsAccumulator acc;
  acc.add(est, gt, &occ, &oof);
  FlowField est2(6, 1), gt2(6, 1);
  est2.u()[4] = 1;
  acc.add(est2, gt2, &occ, &oof);  // all valid: oof errors 0, 0, 1, 0 at pixels 2-5
  EXPECT_DOUBLE_EQ(acc.result().epe_oof, 29.0 / 7);
  Mask small(5, 1);
  EXPECT_THROW(evaluate_flow(est, gt, &occ, &small), std::invalid_argument);
}

}  // namespace

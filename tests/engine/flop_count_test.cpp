// Recorder::add_flops: the nominal arithmetic ops declare, per segment, as `occflow bench
// train` reports it (2 flops a multiply-add; a 1x1-reducible conv counts its centre tap only).
#include <gtest/gtest.h>

#include <algorithm>

#include "engine/ops/conv2d.h"
#include "engine/ops/correlation.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/recorder.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

TEST(FlopCount, ConvAndCorrelationDeclareTheirMultiplyAdds) {
  Context& ctx = testing::context();
  Arena a(ctx, MemoryKind::Device, "flop-count-test");
  const Shape xs{2, 11, 9, 13};
  const int cout = 12;
  const ops::Conv2dParams p{3, 1, 1, true};
  const ops::Conv2dTuning& t = ops::conv2d_tuning(ctx);
  Tensor x = a.tensor(xs), w = a.tensor(cout, xs.c, 3, 3), b = a.tensor(1, 1, 1, cout);
  Tensor y = a.tensor(xs.n, cout, xs.h, xs.w), dy = a.tensor(xs.n, cout, xs.h, xs.w);
  Tensor dx = a.tensor(xs), dw = a.tensor(cout, xs.c, 3, 3), db = a.tensor(1, 1, 1, cout);
  Tensor scratch =
      a.tensor(1, 1, 1, int(ops::conv2d_backward_scratch_floats(xs, cout, p, t, false)));
  const ops::Conv2dParams p16{3, 1, 16, true};
  Tensor fs = a.tensor(1, 1, 1,
                       int(std::max(ops::conv2d_forward_scratch_floats(xs, cout, p, t, false),
                                    ops::conv2d_forward_scratch_floats(xs, cout, p16, t, false))));
  const double pass = 2.0 * xs.n * xs.h * xs.w * cout * xs.c * 9;

  Recorder rec(ctx);
  rec.segment("forward");
  ops::conv2d_forward(rec, x, w, b, y, p, t, fs);
  rec.segment("backward");
  ops::conv2d_backward(rec, dy, y, x, w, dx, dw, db, p, t, false, false, scratch);
  rec.segment("grad-input only");
  ops::conv2d_grad_input(rec, dy, y, w, dx, p, t, false, scratch);
  // Dilation 16 on a 9 x 13 map: only the centre tap lands inside (a 1x1 conv).
  rec.segment("reduced");
  ops::conv2d_forward(rec, x, w, b, y, p16, t, fs);
  // Correlation: a (2r + 1)^2-entry volume of C-long dot products a pixel.
  Tensor fa = a.tensor(xs), fb = a.tensor(xs), vol = a.tensor(xs.n, 9, xs.h, xs.w);
  Tensor dfa = a.tensor(xs), dfb = a.tensor(xs);
  rec.segment("correlation");
  ops::correlation_forward(rec, fa, fb, vol, 1, false);
  ops::correlation_backward(rec, vol, vol, fa, fb, dfa, dfb, 1, false, false);

  const double vol_flops = 2.0 * xs.n * 9 * xs.h * xs.w * xs.c;
  const auto segs = rec.segment_times();
  ASSERT_EQ(segs.size(), 5u);
  EXPECT_DOUBLE_EQ(segs[0].flops, pass);
  EXPECT_DOUBLE_EQ(segs[1].flops, 2 * pass);
  EXPECT_DOUBLE_EQ(segs[2].flops, pass);
  EXPECT_DOUBLE_EQ(segs[3].flops, pass / 9);
  EXPECT_DOUBLE_EQ(segs[4].flops, 3 * vol_flops);
  EXPECT_DOUBLE_EQ(rec.flops(), 4 * pass + pass / 9 + 3 * vol_flops);
}

}  // namespace
}  // namespace occ

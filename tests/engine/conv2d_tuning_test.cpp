// Conv2dTuning: its overrides by name, and inference's tuning (rows4 off), which takes one
// tile at every width, so a graph builds fewer conv pipelines, for the same outputs.
#include <gtest/gtest.h>

#include <set>
#include <stdexcept>
#include <vector>

#include "engine/ops/conv2d.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"

namespace occ {
namespace {

TEST(Conv2dTuning, Rows4IsAKeyOfItsOwn) {
  ops::Conv2dTuning t;
  EXPECT_TRUE(t.rows4);
  t.apply("rows4=0");
  EXPECT_FALSE(t.rows4);
  EXPECT_NE(t.str().find("rows4=0"), std::string::npos);
  EXPECT_THROW(t.apply("rows4=2"), std::invalid_argument);
}

struct ConvRun {
  std::vector<float> y_aligned, y_odd;
  std::set<std::vector<int32_t>> conv_pipelines;  // conv2d_conv's specialisations
};

// Two 3x3 convs, one at a width of 32 (rows of 4 pixels by default) and one at 13 (rows of
// 2), on a fresh context with `inference`'s tuning or the training default.
ConvRun run_convs(bool inference) {
  ContextOptions o;
  o.quiet = true;
  Context ctx(o);
  if (inference) ctx.set_op_settings(ops::Conv2dTuning::for_inference(ctx));
  const ops::Conv2dTuning& t = ops::conv2d_tuning(ctx);
  EXPECT_EQ(t.rows4, !inference);
  Arena a(ctx, MemoryKind::Device, "conv2d-tuning-test");
  const ops::Conv2dParams p{3, 1, 1, true};
  const int cin = 11, cout = 16;
  ConvRun r;
  for (int w : {32, 13}) {
    const Shape xs{2, cin, 9, w};
    Tensor x = a.tensor(xs), wt = a.tensor(cout, cin, 3, 3), b = a.tensor(1, 1, 1, cout);
    Tensor y = a.tensor(xs.n, cout, xs.h, xs.w);
    Tensor fs = a.tensor(1, 1, 1, int(ops::conv2d_forward_scratch_floats(xs, cout, p, t, false)));
    std::vector<float> hx(xs.numel()), hw(size_t(cout) * cin * 9), hb(cout);
    for (size_t i = 0; i < hx.size(); ++i) hx[i] = float(int(i * 37 % 101) - 50) / 25.0f;
    for (size_t i = 0; i < hw.size(); ++i) hw[i] = float(int(i * 53 % 89) - 44) / 200.0f;
    for (size_t i = 0; i < hb.size(); ++i) hb[i] = float(i) / 16.0f - 0.5f;
    upload(ctx, x, hx);
    upload(ctx, wt, hw);
    upload(ctx, b, hb);
    Recorder rec(ctx);
    ops::conv2d_forward(rec, x, wt, b, y, p, t, fs);
    rec.run();
    (w == 32 ? r.y_aligned : r.y_odd) = download(ctx, y);
  }
  for (const auto& bt : ctx.kernels().build_times())
    if (bt.name == "conv2d_conv") r.conv_pipelines.insert(bt.spec);
  return r;
}

TEST(Conv2dTuning, InferencesTilesBuildFewerConvPipelinesForTheSameOutputs) {
  const ConvRun train = run_convs(false), infer = run_convs(true);
  EXPECT_EQ(train.conv_pipelines.size(), 2u);  // the 2 x 4 tile at 32, the 4 x 2 at 13
  EXPECT_EQ(infer.conv_pipelines.size(), 1u);  // the 4 x 2 tile at both
  // A product's order does not depend on the tile: the outputs agree to the bit.
  ASSERT_EQ(train.y_aligned.size(), infer.y_aligned.size());
  for (size_t i = 0; i < train.y_aligned.size(); ++i)
    ASSERT_EQ(train.y_aligned[i], infer.y_aligned[i]) << i;
  EXPECT_EQ(train.y_odd, infer.y_odd);
}

}  // namespace
}  // namespace occ

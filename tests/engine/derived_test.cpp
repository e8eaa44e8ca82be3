// Recorder::derived (tensors made from a source by one dispatch and reused by later ones,
// as conv2d's packed weights): reused under the same key, made fresh again once anything
// writes the source, and a conv after such a write sees the new weights.
#include <gtest/gtest.h>

#include <vector>

#include "engine/ops/conv2d.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

TEST(Derived, ReusedUntilTheSourceIsWritten) {
  Context& ctx = testing::context();
  Arena a(ctx, MemoryKind::Device, "derived-test");
  Tensor src = a.tensor(1, 1, 1, 64), other = a.tensor(1, 1, 1, 64);
  Recorder rec(ctx);
  const Derived d1 = rec.derived(src, "k", 100);
  EXPECT_TRUE(d1.fresh);
  EXPECT_EQ(d1.tensor.numel(), 100);
  const Derived d2 = rec.derived(src, "k", 100);
  EXPECT_FALSE(d2.fresh);
  EXPECT_EQ(d2.tensor.buffer(), d1.tensor.buffer());
  EXPECT_TRUE(rec.derived(src, "another layout", 100).fresh);
  // Another size is another entry: the first one's buffer (bound by dispatches already
  // recorded) stays.
  const Derived big = rec.derived(src, "k", 200);
  EXPECT_TRUE(big.fresh);
  EXPECT_NE(big.tensor.buffer(), d1.tensor.buffer());
  EXPECT_EQ(rec.derived(src, "k", 100).tensor.buffer(), d1.tensor.buffer());
  rec.fill(other, 1.0f);  // another buffer: no effect
  EXPECT_FALSE(rec.derived(src, "k", 100).fresh);
  Tensor part(src.buffer(), src.offset() + 4 * 60, Shape{1, 1, 1, 4});
  rec.fill(part, 2.0f);  // the source's last 4 floats
  EXPECT_TRUE(rec.derived(src, "k", 100).fresh);
  EXPECT_FALSE(rec.derived(src, "k", 100).fresh);
}

// y of conv(x, w) recorded alone (weights packed by this conv).
std::vector<float> conv_alone(Context& ctx, const Tensor& x, const Tensor& w, const Tensor& b,
                              const Tensor& y, const Tensor& scratch, const ops::Conv2dParams& p) {
  Recorder rec(ctx);
  ops::conv2d_forward(rec, x, w, b, y, p, ops::conv2d_tuning(ctx), scratch);
  rec.run();
  return download(ctx, y);
}

TEST(Derived, AConvAfterAWeightWriteSeesTheNewWeights) {
  Context& ctx = testing::context();
  Arena a(ctx, MemoryKind::Device, "derived-conv-test");
  const ops::Conv2dParams p{3, 1, 1, true};
  const Shape xs{2, 11, 9, 13};
  const int cout = 12;
  Tensor x = a.tensor(xs), w = a.tensor(cout, xs.c, 3, 3), b = a.tensor(1, 1, 1, cout);
  Tensor y1 = a.tensor(xs.n, cout, xs.h, xs.w), y2 = a.tensor(xs.n, cout, xs.h, xs.w),
         y3 = a.tensor(xs.n, cout, xs.h, xs.w);
  Tensor scratch = a.tensor(
      1, 1, 1, int(ops::conv2d_forward_scratch_floats(xs, cout, p, ops::conv2d_tuning(ctx))));
  std::vector<float> hx(x.numel()), hw(w.numel()), hb(cout);
  for (size_t i = 0; i < hx.size(); ++i) hx[i] = float(int(i * 37 % 23) - 11) / 8.0f;
  for (size_t i = 0; i < hw.size(); ++i) hw[i] = float(int(i * 53 % 19) - 9) / 16.0f;
  for (int i = 0; i < cout; ++i) hb[i] = 0.125f * float(i - 6);
  upload(ctx, x, hx);
  upload(ctx, b, hb);
  upload(ctx, w, hw);
  const std::vector<float> want1 = conv_alone(ctx, x, w, b, y3, scratch, p);
  // One recording: conv, the weights overwritten by a dispatch-time fill, conv again. The
  // second conv must pack the new weights, not reuse the first conv's packing.
  {
    Recorder rec(ctx);
    ops::conv2d_forward(rec, x, w, b, y1, p, ops::conv2d_tuning(ctx), scratch);
    rec.fill(w, 0.25f);
    ops::conv2d_forward(rec, x, w, b, y2, p, ops::conv2d_tuning(ctx), scratch);
    rec.run();
  }
  const std::vector<float> got1 = download(ctx, y1), got2 = download(ctx, y2);
  const std::vector<float> want2 = conv_alone(ctx, x, w, b, y3, scratch, p);  // w is 0.25 now
  ASSERT_NE(want1, want2);
  EXPECT_EQ(got1, want1);
  EXPECT_EQ(got2, want2);
}

}  // namespace
}  // namespace occ

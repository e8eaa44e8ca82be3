// Conv2dTuning: its overrides by name, inference's tuning (rows4, partial_blocks and
// fit_rows off), which takes one tile at every width, whole channel blocks and the tile's
// rows on any map, and one pair's (rate-1 convs on the dilated pipeline too), so a graph
// builds fewer conv pipelines, for the same outputs.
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

TEST(Conv2dTuning, PartialBlocksAndFitRowsAreKeysOfTheirOwn) {
  ops::Conv2dTuning t;
  EXPECT_TRUE(t.partial_blocks);
  EXPECT_TRUE(t.fit_rows);
  t.apply("partial_blocks=0,fit_rows=0");
  EXPECT_FALSE(t.partial_blocks);
  EXPECT_FALSE(t.fit_rows);
  EXPECT_NE(t.str().find("partial_blocks=0,fit_rows=0"), std::string::npos);
}

TEST(Conv2dTuning, LanesAreAKeyOfTheirOwn) {
  ops::Conv2dTuning t;
  EXPECT_EQ(t.lanes, 8);
  t.apply("lanes=16");
  EXPECT_EQ(t.lanes, 16);
  EXPECT_NE(t.str().find("lanes=16"), std::string::npos);
  EXPECT_THROW(t.apply("lanes=12"), std::invalid_argument);
  EXPECT_THROW(t.apply("lanes=32"), std::invalid_argument);
}

// The device's tuning takes 16 lanes exactly where it runs the packed kernels on subgroups
// 16 wide (lavapipe at 512 bits), else 8.
TEST(Conv2dTuning, LanesFollowTheDevicesSubgroups) {
  ContextOptions o;
  o.quiet = true;
  Context ctx(o);
  VkPhysicalDeviceSubgroupProperties sg{};
  sg.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES;
  VkPhysicalDeviceProperties2 pr{};
  pr.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  pr.pNext = &sg;
  vkGetPhysicalDeviceProperties2(ctx.physical(), &pr);
  const ops::Conv2dTuning& t = ops::conv2d_tuning(ctx);
  EXPECT_EQ(t.lanes, t.packed && sg.subgroupSize == 16 ? 16 : 8)
      << "subgroup size " << sg.subgroupSize << ", packed " << t.packed;
  // Grad-weight takes two output blocks a workgroup where it runs 16 lanes (measured there).
  EXPECT_EQ(t.grad_weight_blocks(), t.lanes == 16 ? 2 : 1);
}

TEST(Conv2dTuning, GradWeightBlocksAreAKeyOfTheirOwn) {
  ops::Conv2dTuning t;
  // By default the lanes decide, also where an override changes them.
  EXPECT_EQ(t.gw_blocks, 0);
  EXPECT_EQ(t.grad_weight_blocks(), 1);
  t.apply("lanes=16");
  EXPECT_EQ(t.grad_weight_blocks(), 2);
  t.apply("gw_blocks=1");
  EXPECT_EQ(t.grad_weight_blocks(), 1);
  t.apply("lanes=8,gw_blocks=2");
  EXPECT_EQ(t.grad_weight_blocks(), 2);
  EXPECT_NE(t.str().find("gw_blocks=2"), std::string::npos);
  EXPECT_THROW(t.apply("gw_blocks=3"), std::invalid_argument);
  EXPECT_THROW(t.apply("gw_blocks=-1"), std::invalid_argument);
}

// One 3x3 conv: input channels, output channels, height, width, dilation.
struct ConvShape {
  int cin, cout, h, w, dil;
};

struct ConvRun {
  std::vector<std::vector<float>> y;              // each conv's output
  std::set<std::vector<int32_t>> conv_pipelines;  // conv2d_conv's specialisations
};

enum class Tuning { kTraining, kInference, kOnePair };

// The convs on a fresh context with the training default or an inference tuning.
ConvRun run_convs(Tuning tuning, const std::vector<ConvShape>& convs) {
  ContextOptions o;
  o.quiet = true;
  Context ctx(o);
  if (tuning == Tuning::kInference) ctx.set_op_settings(ops::Conv2dTuning::for_inference(ctx));
  if (tuning == Tuning::kOnePair) ctx.set_op_settings(ops::Conv2dTuning::for_one_pair(ctx));
  const ops::Conv2dTuning& t = ops::conv2d_tuning(ctx);
  const bool inference = tuning != Tuning::kTraining;
  EXPECT_EQ(t.rows4, !inference);
  EXPECT_EQ(t.partial_blocks, !inference);
  EXPECT_EQ(t.fit_rows, !inference);
  EXPECT_EQ(t.dil_shared_rate1, tuning == Tuning::kOnePair);
  Arena a(ctx, MemoryKind::Device, "conv2d-tuning-test");
  ConvRun r;
  for (const ConvShape& cs : convs) {
    const ops::Conv2dParams p{3, 1, cs.dil, true};
    const int cin = cs.cin, cout = cs.cout;
    const Shape xs{2, cin, cs.h, cs.w};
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
    r.y.push_back(download(ctx, y));
  }
  for (const auto& bt : ctx.kernels().build_times())
    if (bt.name == "conv2d_conv") r.conv_pipelines.insert(bt.spec);
  return r;
}

// A product's order depends neither on the tile nor on the padding's products (zeros, or
// channels not stored): the outputs agree (== on floats).
void expect_same_outputs(const ConvRun& a, const ConvRun& b) {
  ASSERT_EQ(a.y.size(), b.y.size());
  for (size_t k = 0; k < a.y.size(); ++k) {
    ASSERT_EQ(a.y[k].size(), b.y[k].size()) << "conv " << k;
    for (size_t i = 0; i < a.y[k].size(); ++i) ASSERT_EQ(a.y[k][i], b.y[k][i]) << k << " " << i;
  }
}

TEST(Conv2dTuning, InferencesTilesBuildFewerConvPipelinesForTheSameOutputs) {
  // Widths of 32 (rows of 4 pixels by default) and 13 (rows of 2).
  const std::vector<ConvShape> convs{{11, 16, 9, 32, 1}, {11, 16, 9, 13, 1}};
  const ConvRun train = run_convs(Tuning::kTraining, convs),
                infer = run_convs(Tuning::kInference, convs);
  EXPECT_EQ(train.conv_pipelines.size(), 2u);  // the 2 x 4 tile at 32, the 4 x 2 at 13
  EXPECT_EQ(infer.conv_pipelines.size(), 1u);  // the 4 x 2 tile at both
  expect_same_outputs(train, infer);
}

TEST(Conv2dTuning, InferencesWholeBlocksAndRowsShareTheFullBlocksPipeline) {
  // A full block of 16 output channels, a lone block of 12 of its 16, a lone input block of
  // 3 channels (an image), a 3-row map and a dilation near the map's height.
  const std::vector<ConvShape> convs{{11, 16, 9, 13, 1},
                                     {11, 12, 9, 13, 1},
                                     {3, 16, 9, 13, 1},
                                     {11, 16, 3, 13, 1},
                                     {11, 16, 9, 13, 4}};
  const ConvRun train = run_convs(Tuning::kTraining, convs),
                infer = run_convs(Tuning::kInference, convs);
  // Training: the full block, NCH 12, CU 3, R 3, and the dilated conv's R 3 (the dilation a
  // push constant); inference: the full block and the dilated one.
  EXPECT_EQ(train.conv_pipelines.size(), 5u);
  EXPECT_EQ(infer.conv_pipelines.size(), 2u);
  expect_same_outputs(train, infer);
}

TEST(Conv2dTuning, OnePairsRateOneConvsShareTheDilatedPipeline) {
  // Rate 1 at an aligned width and an odd one, rates 2 and 8.
  const std::vector<ConvShape> convs{
      {11, 16, 9, 32, 1}, {11, 16, 9, 13, 1}, {11, 16, 9, 13, 2}, {11, 16, 9, 13, 8}};
  const ConvRun infer = run_convs(Tuning::kInference, convs),
                pair = run_convs(Tuning::kOnePair, convs);
  // Inference: rate 1 (the 4 x 2 tile at both widths) and the dilated rates; one pair: one.
  EXPECT_EQ(infer.conv_pipelines.size(), 2u);
  EXPECT_EQ(pair.conv_pipelines.size(), 1u);
  expect_same_outputs(infer, pair);
  ops::Conv2dTuning t;
  t.apply("dil_shared_rate1=1");
  EXPECT_TRUE(t.dil_shared_rate1);
  EXPECT_NE(t.str().find("dil_shared_rate1=1"), std::string::npos);
}

}  // namespace
}  // namespace occ

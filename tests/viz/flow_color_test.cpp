// The flow colour shader against its CPU definition, to the byte; the wheel's cardinal
// colours; the classic formula's conventions (Baker et al. 2011).
#include "viz/flow_color.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "engine/runtime/arena.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/transfer.h"
#include "reference/flow_color_ref.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

// Runs the shader on a (N,2,H,W) field with an optional mask.
std::vector<float> gpu_colour(const ref::RefTensor& f, const ref::RefTensor* valid,
                              float max_flow) {
  Context& ctx = testing::context();
  Arena arena(ctx, MemoryKind::Device, "flow_color test");
  Tensor tf = arena.tensor(f.s), ty = arena.tensor({f.s.n, 3, f.s.h, f.s.w}), tm;
  upload(ctx, tf, f.to_float());
  if (valid) {
    tm = arena.tensor(valid->s);
    upload(ctx, tm, valid->to_float());
  }
  fill(ctx, ty, std::numeric_limits<float>::quiet_NaN());
  Recorder rec(ctx);
  viz::flow_color(rec, tf, tm, ty, max_flow);
  rec.run();
  return download(ctx, ty);
}

std::array<int, 3> pixel(const std::vector<float>& rgb, int hw, int i) {
  return {int(rgb[i]), int(rgb[hw + i]), int(rgb[2 * hw + i])};
}

TEST(FlowColor, ShaderMatchesReferenceToTheByteOnEveryHueAndMagnitude) {
  // A dense grid of vectors from -3 max to 3 max in u and v: every hue at every magnitude
  // up to 4.2 max_flow (dimmed beyond 1), plus a band of invalid pixels (mask, NaN, 1e10).
  const int H = 301, W = 301;
  const float max_flow = 4.5f;
  ref::RefTensor f({2, 2, H, W}), valid({2, 1, H, W}, 1.0);
  for (int n = 0; n < 2; ++n)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        double s = n == 0 ? 3.0 : 0.05;  // the second sample zooms in on small magnitudes
        f.at(n, 0, y, x) = float(s * max_flow * (x - 150) / 150.0);
        f.at(n, 1, y, x) = float(s * max_flow * (y - 150) / 150.0);
        if (y % 37 == 5) valid.at(n, 0, y, x) = 0;
        if (y % 53 == 7)
          f.at(n, x % 2, y, x) = x % 3 ? std::numeric_limits<float>::quiet_NaN() : 1e10f;
      }
  std::vector<float> got = gpu_colour(f, &valid, max_flow);
  ref::RefTensor want = ref::flow_color(f, &valid, max_flow);
  ASSERT_EQ(got.size(), want.d.size());
  size_t mismatches = 0, black = 0, dimmed_seen = 0;
  for (size_t i = 0; i < got.size(); ++i) mismatches += got[i] != float(want.d[i]);
  EXPECT_EQ(mismatches, 0u);
  // The field really covers invalid pixels, dimmed ones and every wheel segment.
  for (int n = 0; n < 2; ++n)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        int r = int(want.at(n, 0, y, x)), g = int(want.at(n, 1, y, x)),
            b = int(want.at(n, 2, y, x));
        if (valid.at(n, 0, y, x) == 0) {
          EXPECT_EQ(r + g + b, 0);
        }
        black += r + g + b == 0;
        dimmed_seen += std::max({r, g, b}) == 191;
      }
  EXPECT_GT(black, size_t(W * 8));
  EXPECT_GT(dimmed_seen, 1000u);
}

TEST(FlowColor, CardinalDirectionsFollowTheMiddleburyWheel) {
  // Beyond max_flow the colour is 0.75 x the wheel colour, which pins the hue exactly:
  // right = wheel[0] red, down = between wheel[13] and [14] (orange-yellow),
  // left = wheel[27] (cyan-blue), up = between wheel[40] and [41] (blue-violet).
  struct Case {
    const char* name;
    float u, v;
    std::array<int, 3> dimmed;
  } cases[] = {{"right", 1, 0, {191, 0, 0}},
               {"down", 0, 1, {191, 172, 0}},
               {"left", -1, 0, {0, 157, 191}},
               {"up", 0, -1, {66, 0, 191}}};
  ref::RefTensor f({1, 2, 3, 4});
  for (int i = 0; i < 4; ++i)
    for (int row = 0; row < 3; ++row) {
      double r = row == 0 ? 2.0 : row == 1 ? 0.5 : 0.0;  // dimmed, half saturated, zero
      f.at(0, 0, row, i) = cases[i].u * r;
      f.at(0, 1, row, i) = cases[i].v * r;
    }
  std::vector<float> got = gpu_colour(f, nullptr, 1.0f);
  ref::RefTensor want = ref::flow_color(f, nullptr, 1.0f);
  for (int i = 0; i < 4; ++i) {
    SCOPED_TRACE(cases[i].name);
    EXPECT_EQ(pixel(got, 12, i), cases[i].dimmed);
    EXPECT_EQ(pixel(want.to_float(), 12, i), cases[i].dimmed);
    // Half-way: col = 1 - 0.5 (1 - wheel); the classic formula agrees within one level.
    auto half = pixel(got, 12, 4 + i);
    auto classic = ref::flow_color_classic(cases[i].u * 0.5, cases[i].v * 0.5, true, 1.0);
    for (int b = 0; b < 3; ++b) EXPECT_NEAR(half[b], std::floor(classic[b] + 0.5), 1.0);
    EXPECT_EQ(pixel(got, 12, 8 + i), (std::array<int, 3>{255, 255, 255}));  // zero = white
  }
  // Right is red-dominant (the red region), as in Baker et al.
  auto right = pixel(got, 12, 4);
  EXPECT_EQ(right[0], 255);
  EXPECT_EQ(right[1], right[2]);
  EXPECT_LT(right[1], 130);
}

TEST(FlowColor, WheelIsTheClassic55ColourWheel) {
  const auto& w = ref::middlebury_wheel();
  EXPECT_EQ(w.size(), 55u);
  EXPECT_EQ(w[0], (std::array<int, 3>{255, 0, 0}));     // red
  EXPECT_EQ(w[15], (std::array<int, 3>{255, 255, 0}));  // yellow
  EXPECT_EQ(w[21], (std::array<int, 3>{0, 255, 0}));    // green
  EXPECT_EQ(w[25], (std::array<int, 3>{0, 255, 255}));  // cyan
  EXPECT_EQ(w[36], (std::array<int, 3>{0, 0, 255}));    // blue
  EXPECT_EQ(w[49], (std::array<int, 3>{255, 0, 255}));  // magenta
  EXPECT_EQ(w[54], (std::array<int, 3>{255, 0, 43}));
}

TEST(FlowColor, RejectsBadArguments) {
  Context& ctx = testing::context();
  Arena arena(ctx, MemoryKind::Device, "flow_color args");
  Tensor f = arena.tensor({1, 2, 4, 4}), y = arena.tensor({1, 3, 4, 4});
  Recorder rec(ctx);
  EXPECT_THROW(viz::flow_color(rec, f, Tensor(), y, 0.0f), std::invalid_argument);
  EXPECT_THROW(viz::flow_color(rec, f, Tensor(), y, std::nanf("")), std::invalid_argument);
  EXPECT_THROW(viz::flow_color(rec, y, Tensor(), y, 1.0f), std::invalid_argument);
  EXPECT_THROW(viz::flow_color(rec, f, Tensor(), f, 1.0f), std::invalid_argument);
  EXPECT_THROW(viz::flow_color(rec, f, arena.tensor({1, 1, 4, 5}), y, 1.0f), std::invalid_argument);
}

}  // namespace
}  // namespace occ

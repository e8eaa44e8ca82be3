// The tile plan of large frames (net/tiles.h): the fewest tiles within the pixel budget,
// one size, covering the frame with at least the overlap between neighbours, and blend
// weights that ramp only on sides that border another tile.
#include "net/tiles.h"

#include <gtest/gtest.h>

#include <array>

namespace occ::net {
namespace {

void expect_covers(const TilePlan& p, int w, int h, int overlap) {
  ASSERT_FALSE(p.x0.empty());
  ASSERT_FALSE(p.y0.empty());
  EXPECT_EQ(p.x0.front(), 0);
  EXPECT_EQ(p.y0.front(), 0);
  EXPECT_EQ(p.x0.back() + p.tile_w, w);
  EXPECT_EQ(p.y0.back() + p.tile_h, h);
  for (size_t i = 1; i < p.x0.size(); ++i) EXPECT_GE(p.x0[i - 1] + p.tile_w - p.x0[i], overlap);
  for (size_t i = 1; i < p.y0.size(); ++i) EXPECT_GE(p.y0[i - 1] + p.tile_h - p.y0[i], overlap);
}

TEST(Tiles, AFrameWithinTheBudgetIsOneTile) {
  const TilePlan p = plan_tiles(1920, 1080, TileOptions{});
  EXPECT_FALSE(p.tiled());
  EXPECT_EQ(p.tile_w, 1920);
  EXPECT_EQ(p.tile_h, 1080);
}

TEST(Tiles, A4kFrameIsSixTilesOfOneSize) {
  const TileOptions o;
  const TilePlan p = plan_tiles(3840, 2160, o);
  EXPECT_EQ(p.x0.size(), 3u);
  EXPECT_EQ(p.y0.size(), 2u);
  EXPECT_EQ(p.tile_w, 1408);
  EXPECT_EQ(p.tile_h, 1152);
  EXPECT_LE((p.tile_w + 63) / 64 * 64 * ((p.tile_h + 63) / 64 * 64), o.max_pixels);
  expect_covers(p, 3840, 2160, o.overlap);
}

TEST(Tiles, OddSizesAndSmallBudgets) {
  for (auto [w, h, budget, overlap] : {std::array<int, 4>{1242, 375, 640 * 384, 128},
                                       {7681, 4321, 2048 * 1152, 128},
                                       {300, 5000, 256 * 512, 32},
                                       {65, 65, 64 * 64, 0}}) {
    const TilePlan p = plan_tiles(w, h, {budget, overlap});
    SCOPED_TRACE(::testing::Message() << w << "x" << h << " budget " << budget);
    EXPECT_TRUE(p.tiled());
    EXPECT_LE((p.tile_w + 63) / 64 * 64 * ((p.tile_h + 63) / 64 * 64), budget);
    expect_covers(p, w, h, overlap);
  }
  EXPECT_THROW(plan_tiles(100, 100, {100, 8}), std::invalid_argument);
}

TEST(Tiles, WeightsRampOnlyTowardsNeighbours) {
  // A tile at the frame's left edge with a neighbour on its right.
  EXPECT_FLOAT_EQ(tile_weight(0, 200, 0, 500, 64), 1.0f);
  EXPECT_LT(tile_weight(199, 200, 0, 500, 64), 0.01f);
  EXPECT_GT(tile_weight(199, 200, 0, 500, 64), 0.0f);
  EXPECT_FLOAT_EQ(tile_weight(100, 200, 0, 500, 64), 1.0f);
  // A middle tile ramps on both sides; a lone tile never.
  EXPECT_LT(tile_weight(0, 200, 100, 500, 64), 0.01f);
  EXPECT_NEAR(tile_weight(32, 200, 100, 500, 64), 32.5f / 64, 1e-6);
  EXPECT_FLOAT_EQ(tile_weight(0, 500, 0, 500, 64), 1.0f);
  EXPECT_FLOAT_EQ(tile_weight(499, 500, 0, 500, 64), 1.0f);
}

}  // namespace
}  // namespace occ::net

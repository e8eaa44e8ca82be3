// The graph's occlusion op (net::occlusion_mask, SPEC §3) on scenes with known occlusion:
// a square moving over a static background, with the true forward and backward flows.
// M_f must be exactly the band of frame-1 background that the square covers in frame 2,
// M_b the band of frame-2 background it uncovered, nothing else.
#include <gtest/gtest.h>

#include "model_harness.h"
#include "net/occlusion.h"
#include "reference/loss_ref.h"

namespace occ::net {
namespace {

using namespace testing;

struct Square {
  int x0, y0, size, du, dv;  // frame-1 square [x0, x0 + size) x [y0, y0 + size), moving by (du, dv)
  bool in1(int x, int y) const { return x >= x0 && x < x0 + size && y >= y0 && y < y0 + size; }
  bool in2(int x, int y) const { return in1(x - du, y - dv); }
};

TEST(OcclusionScene, MovingSquareOccludedBandsFoundVisiblePixelsNot) {
  const int H = 48, W = 64;
  // Two scenes in one batch (N = 2) so the partner pairing n <-> n + N is exercised too.
  const std::vector<Square> scenes = {{20, 16, 16, 6, 0}, {24, 12, 16, -4, 5}};
  const int N = int(scenes.size());
  std::vector<float> flow(size_t(2 * N) * 2 * H * W, 0.0f);
  auto at = [&](int n, int c, int y, int x) -> float& {
    return flow[((size_t(n) * 2 + c) * H + y) * W + x];
  };
  for (int n = 0; n < N; ++n)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const Square& s = scenes[size_t(n)];
        if (s.in1(x, y)) {  // V_f: the square moves, the background is static
          at(n, 0, y, x) = float(s.du);
          at(n, 1, y, x) = float(s.dv);
        }
        if (s.in2(x, y)) {  // V_b: frame-2 square pixels point back
          at(N + n, 0, y, x) = float(-s.du);
          at(N + n, 1, y, x) = float(-s.dv);
        }
      }

  Graph g(ctx());
  Value f = g.input("flow", {2 * N, 2, H, W});
  Value m = occlusion_masks(g, f, 0.05f, 0.5f).occ;
  g.keep(m, "mask");
  g.compile();
  g.upload("flow", flow);
  g.run();
  const std::vector<float> mask = g.read("mask");
  const ref::OcclusionRef want =
      ref::occlusion_masks(ref::RefTensor::from_float({2 * N, 2, H, W}, flow), 0.05, 0.5);

  for (int n = 0; n < N; ++n) {
    const Square& s = scenes[size_t(n)];
    int band_f = 0, band_b = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        // Frame 1: background hidden by the square in frame 2. Frame 2: background
        // the square covered in frame 1 (uncovered now), whose match in frame 1 is hidden.
        const bool occ_f = !s.in1(x, y) && s.in2(x, y);
        const bool occ_b = !s.in2(x, y) && s.in1(x, y);
        band_f += occ_f;
        band_b += occ_b;
        const float mf = mask[(size_t(n) * H + y) * W + x];
        const float mb = mask[(size_t(N + n) * H + y) * W + x];
        EXPECT_EQ(mf, occ_f ? 1.0f : 0.0f) << "scene " << n << " M_f at " << x << "," << y;
        EXPECT_EQ(mb, occ_b ? 1.0f : 0.0f) << "scene " << n << " M_b at " << x << "," << y;
        EXPECT_EQ(double(mf), want.occ.at(n, 0, y, x));
        EXPECT_EQ(double(mb), want.occ.at(N + n, 0, y, x));
      }
    // The band is |du| columns by the square's height (plus the |dv| rows for a diagonal
    // move, less their overlap): never empty.
    EXPECT_EQ(band_f, s.size * s.size - (s.size - std::abs(s.du)) * (s.size - std::abs(s.dv)));
    EXPECT_EQ(band_b, band_f);
  }
}

// Sub-pixel motion: the square moves by 5.5 px, so the band's edge columns are bilinear
// blends. Pixels well inside the covered band are occluded; the square itself and the
// static background away from it are visible.
TEST(OcclusionScene, SubpixelMotionInteriorOfTheBand) {
  const int H = 40, W = 64, x0 = 16, y0 = 12, S = 16;
  const float du = 5.5f;
  std::vector<float> flow(size_t(2) * 2 * H * W, 0.0f);
  auto at = [&](int n, int c, int y, int x) -> float& {
    return flow[((size_t(n) * 2 + c) * H + y) * W + x];
  };
  for (int y = y0; y < y0 + S; ++y) {
    for (int x = x0; x < x0 + S; ++x) at(0, 0, y, x) = du;
    // The frame-2 square covers [x0 + 5.5, x0 + 21.5): pixel centres x0 + 6 .. x0 + 21.
    for (int x = x0 + 6; x < x0 + S + 6; ++x) at(1, 0, y, x) = -du;
  }
  Graph g(ctx());
  Value f = g.input("flow", {2, 2, H, W});
  g.keep(occlusion_masks(g, f, 0.05f, 0.5f).occ, "mask");
  g.compile();
  g.upload("flow", flow);
  g.run();
  const std::vector<float> mask = g.read("mask");
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const bool rows = y >= y0 && y < y0 + S;
      const float mf = mask[size_t(y) * W + x];
      if (rows && x >= x0 + S && x < x0 + S + 6) {
        EXPECT_EQ(mf, 1.0f) << x << "," << y;  // covered band
      } else if (!rows || x != x0) {
        // The square and the background. Skipped: the square's first column, which lands
        // on x0 + 21.5, half on the frame-2 square's edge (a genuine blend).
        EXPECT_EQ(mf, 0.0f) << x << "," << y;
      }
    }
}

}  // namespace
}  // namespace occ::net

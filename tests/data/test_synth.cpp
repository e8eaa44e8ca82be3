// The synthetic generator: exact flow (warping reconstructs frame 1 where visible), occlusion
// masks on a scene with a known occluded band, determinism, the dataset round trip and speed.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>

#include "data/dataset.h"
#include "data/flow_ops.h"
#include "data/synth/generator.h"
#include "data/synth/texture.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
using occ::Rng;
using namespace occ::data::synth;

// Mean |frame 1 - warp(frame 2, flow)| (RGB, 0..1) over pixels with no occlusion.
double visible_error(const Image& a, const Image& b, const FlowField& f, const Mask& occ,
                     size_t* n_out) {
  Image w = warp_image(b, f);
  double s = 0;
  size_t n = 0;
  for (size_t i = 0; i < occ.data.size(); ++i) {
    if (occ.data[i]) continue;
    for (int c = 0; c < 3; ++c) s += std::fabs(a.plane(c)[i] - w.plane(c)[i]);
    ++n;
  }
  *n_out = n;
  return s / (3.0 * n);
}

TEST(Synth, WarpWithGroundTruthReconstructsVisiblePixels) {
  SynthConfig cfg;
  for (uint64_t i = 1; i <= 4; ++i) {
    Rendered r = generate(cfg, 7, i);
    size_t n = 0, nb = 0;
    double e = visible_error(r.img1, r.img2, r.flow, r.occ, &n);
    double eb = visible_error(r.img2, r.img1, r.flow_b, r.occ_b, &nb);
    // Against zero flow on the same pixels the error is many times larger.
    FlowField zero(cfg.w, cfg.h);
    size_t nz = 0;
    double ez = visible_error(r.img1, r.img2, zero, r.occ, &nz);
    std::printf("sample %d: visible error %.4f / %.4f, zero flow %.4f, occ %zu\n", int(i), e, eb,
                ez, r.occ.count());
    EXPECT_GT(n, size_t(0.5 * cfg.w * cfg.h));
    EXPECT_LT(e, 0.01) << "sample " << i;
    EXPECT_LT(eb, 0.01) << "sample " << i;
    EXPECT_GT(ez, 4 * e) << "sample " << i;
    // Occlusion happens, and the background motion takes some pixels out of the frame.
    EXPECT_GT(r.occ.count(), 0u);
    // oof is part of occ, and matches the flow's own in-frame test.
    Mask in = in_frame_mask(r.flow);
    for (size_t k = 0; k < in.data.size(); ++k) {
      ASSERT_EQ(r.oof.data[k], !in.data[k]);
      if (r.oof.data[k]) {
        ASSERT_TRUE(r.occ.data[k]);
      }
    }
  }
}

TEST(Synth, ForwardAndBackwardFlowAreConsistentOnVisiblePixels) {
  Rendered r = generate(SynthConfig{}, 3, 1);
  // Exact for an affine layer, except where the bilinear footprint of V_b straddles a
  // layer edge: the bulk must agree to 1e-3 px.
  size_t bad = 0, n = 0;
  for (int y = 0; y < r.flow.h; ++y)
    for (int x = 0; x < r.flow.w; ++x) {
      size_t i = size_t(y) * r.flow.w + x;
      if (r.occ.data[i]) continue;
      float qx = x + r.flow.u()[i], qy = y + r.flow.v()[i];
      float bu = sample_bilinear(r.flow_b.u(), r.flow.w, r.flow.h, qx, qy);
      float bv = sample_bilinear(r.flow_b.v(), r.flow.w, r.flow.h, qx, qy);
      ++n;
      bad += std::hypot(r.flow.u()[i] + bu, r.flow.v()[i] + bv) > 1e-3;
    }
  EXPECT_LT(double(bad) / n, 0.05);
}

// Static background, one 20 x 20 square (pixels 21..40) moving right by 8 px.
Scene square_scene() {
  Scene s;
  s.w = 64;
  s.h = 48;
  Rng rng(5);
  Layer bg;
  bg.texture = Texture::random(rng, 64);
  s.layers.push_back(bg);
  Layer sq;
  sq.shape.kind = Shape::kPolygon;
  sq.shape.px = {20.5, 40.5, 40.5, 20.5};
  sq.shape.py = {20.5, 20.5, 40.5, 40.5};
  sq.shape.finalize();
  sq.texture = Texture::random(rng, 20);
  sq.to_frame[1] = Affine::translate(8, 0);
  s.layers.push_back(sq);
  return s;
}

TEST(Synth, OcclusionMasksOfAMovingSquare) {
  Rendered r = render(square_scene());
  // Frame 1: the background band the square moves onto (x 41..48) is hidden in frame 2.
  // Frame 2: the band it uncovers (x 21..28) was under the square in frame 1.
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const bool rows = y >= 21 && y <= 40;
      EXPECT_EQ(r.occ.at(y, x), rows && x >= 41 && x <= 48) << x << "," << y;
      EXPECT_EQ(r.occ_b.at(y, x), rows && x >= 21 && x <= 28) << x << "," << y;
      const bool on_square1 = rows && x >= 21 && x <= 40;
      EXPECT_EQ(r.flow.u()[y * 64 + x], on_square1 ? 8.f : 0.f);
      const bool on_square2 = rows && x >= 29 && x <= 48;
      EXPECT_EQ(r.flow_b.u()[y * 64 + x], on_square2 ? -8.f : 0.f);
    }
  EXPECT_EQ(r.occ.count(), 160u);
  EXPECT_EQ(r.oof.count(), 0u);
  // The square's texture moved with it.
  for (int c = 0; c < 3; ++c) EXPECT_EQ(r.img1.at(c, 30, 25), r.img2.at(c, 30, 33));
}

TEST(Synth, OutOfFrameMaskUnderBackgroundTranslation) {
  Scene s = square_scene();
  s.layers.resize(1);
  s.layers[0].to_frame[1] = Affine::translate(-3, 2);  // camera pans: content moves left/down
  Rendered r = render(s);
  // Pixels x <= 2 or y >= h - 2 leave the frame.
  size_t expect = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      bool out = x < 3 || y > 45;
      expect += out;
      EXPECT_EQ(r.oof.at(y, x), out);
      EXPECT_EQ(r.occ.at(y, x), out);
    }
  EXPECT_EQ(r.oof.count(), expect);
}

TEST(Synth, DeterministicBySeedAndIndex) {
  SynthConfig cfg;
  cfg.noise = 0.02;
  cfg.brightness = 0.2;
  cfg.blur = 0.7;
  Rendered a = generate(cfg, 11, 5), b = generate(cfg, 11, 5), c = generate(cfg, 12, 5);
  EXPECT_EQ(a.img1.data, b.img1.data);
  EXPECT_EQ(a.img2.data, b.img2.data);
  EXPECT_EQ(a.flow.data, b.flow.data);
  EXPECT_EQ(a.occ.data, b.occ.data);
  EXPECT_NE(a.img1.data, c.img1.data);
  EXPECT_NE(a.flow.data, c.flow.data);
}

TEST(Synth, OptionsChangeTheFrames) {
  SynthConfig plain;
  Rendered p = generate(plain, 2, 1);
  SynthConfig bright = plain;
  bright.brightness = 0.5;
  Rendered b = generate(bright, 2, 1);
  EXPECT_EQ(p.img1.data, b.img1.data);  // only frame 2 changes
  EXPECT_NE(p.img2.data, b.img2.data);
  EXPECT_EQ(p.flow.data, b.flow.data);
  // Finer texture: same motion, more high-frequency content (sum |d/dx| of frame 1 over a
  // few samples; one sample may be dominated by its edges).
  SynthConfig fine = plain;
  fine.detail = 4;
  EXPECT_EQ(p.flow.data, generate(fine, 2, 1).flow.data);
  auto roughness = [](const SynthConfig& cfg) {
    double s = 0;
    for (int i = 1; i <= 8; ++i) {
      const auto im = generate(cfg, 2, uint64_t(i)).img1;
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < im.h; ++y)
          for (int x = 1; x < im.w; ++x)
            s += std::fabs(im.data[(size_t(c) * im.h + y) * im.w + x] -
                           im.data[(size_t(c) * im.h + y) * im.w + x - 1]);
    }
    return s;
  };
  EXPECT_GT(roughness(fine), 1.3 * roughness(plain));
  SynthConfig still = plain;
  still.background = {0, 0, 0};
  still.min_shapes = still.max_shapes = 0;
  Rendered s = generate(still, 2, 1);
  for (float v : s.flow.data) ASSERT_EQ(v, 0.f);
  EXPECT_EQ(s.occ.count(), 0u);
  EXPECT_EQ(s.img1.data, s.img2.data);
}

// --stripes: the share of textures with stripes, from none to all; a striped texture varies
// along the stripes' normal only, so its frames change with them.
TEST(Synth, StripeShare) {
  Rng rng(3);
  int striped_default = 0;
  for (int i = 0; i < 200; ++i) {
    EXPECT_EQ(Texture::random(rng, 32, 0.0).stripe_amp, 0.0);
    EXPECT_GT(Texture::random(rng, 32, 1.0).stripe_amp, 0.0);
    striped_default += Texture::random(rng, 32).stripe_amp > 0;
  }
  EXPECT_GT(striped_default, 70);  // 0.5 of 200, well inside binomial noise
  EXPECT_LT(striped_default, 130);
  SynthConfig none;
  none.stripe_probability = 0;
  SynthConfig all = none;
  all.stripe_probability = 1;
  EXPECT_NE(generate(none, 2, 1).img1.data, generate(all, 2, 1).img1.data);
}

TEST(Synth, WritesAChairsLayoutDataset) {
  auto dir = occ::testing::temp_dir("synth");
  SynthConfig cfg;
  cfg.w = 48;
  cfg.h = 32;
  cfg.val_fraction = 0.25;
  write_synth_dataset(dir, 8, cfg, 99);
  auto all = open_dataset("synth", dir);
  ASSERT_EQ(all->size(), 8u);
  EXPECT_EQ(open_dataset("chairs", dir, "val")->size(), 2u);
  EXPECT_EQ(open_dataset("synth", dir, "train")->size(), 6u);
  Sample s = all->get(2);
  Rendered r = generate(cfg, 99, 3);
  EXPECT_EQ(s.name, "00003");
  ASSERT_TRUE(s.flow && s.flow_b && s.occ && s.occ_b && s.oof);
  EXPECT_EQ(s.flow->data, r.flow.data);  // .flo is lossless
  EXPECT_EQ(s.flow_b->data, r.flow_b.data);
  EXPECT_EQ(s.occ->data, r.occ.data);
  EXPECT_EQ(s.occ_b->data, r.occ_b.data);
  EXPECT_EQ(s.oof->data, r.oof.data);
  for (size_t i = 0; i < s.img1.data.size(); ++i)
    ASSERT_NEAR(s.img1.data[i], r.img1.data[i], 0.5 / 255 + 1e-6);
  EXPECT_TRUE(std::filesystem::exists(dir / "synth.json"));
}

TEST(Synth, CommandLine) {
  const std::string bin = occ::testing::occflow_binary();
  auto dir = occ::testing::temp_dir("synthcli");
  std::string cmd = bin + " synth --out " + dir.string() +
                    " --count 3 --size 24x40 --seed 5 --shapes 2-3 --noise 0.01 --blur 0.5 "
                    "--brightness 0.1 --detail 2 > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  auto ds = open_dataset("synth", dir);
  ASSERT_EQ(ds->size(), 3u);
  Sample s = ds->get(0);
  EXPECT_EQ(s.img1.w, 40);
  EXPECT_EQ(s.img1.h, 24);
  std::string bad =
      std::string(bin) + " synth --out " + dir.string() + " --size 12xfoo 2> /dev/null";
  EXPECT_NE(std::system(bad.c_str()), 0);
}

TEST(Synth, FastEnough) {
  SynthConfig cfg;  // 128 x 128
  generate(cfg, 1, 1);
  const int n = 10;
  auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) generate(cfg, 1, uint64_t(i));
  double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / n;
  std::printf("synth: %.2f ms per 128x128 pair\n", ms);
  EXPECT_LT(ms, 50.0);
}

}  // namespace

// Augmentation (raw windows, p0, flips, swap, jitter) and the background loader's
// determinism across thread counts.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "data/augment.h"
#include "data/dataset.h"
#include "data/flow_ops.h"
#include "data/loader.h"
#include "data/synth/generator.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
using occ::Rng;

Sample synth_sample(int w, int h, uint64_t i, bool backward = true, bool shapes = true) {
  synth::SynthConfig cfg;
  cfg.w = w;
  cfg.h = h;
  synth::Rendered r;
  if (shapes) {
    r = synth::generate(cfg, 21, i);
  } else {
    // Background only, under a known strong camera motion (u and v both far from 0): no
    // layer edges, so the warp is accurate on every visible pixel and any sign or frame
    // mix-up shows.
    synth::Scene sc;
    sc.w = w;
    sc.h = h;
    Rng rng(i);
    synth::Layer bg;
    bg.texture = synth::Texture::random(rng, std::max(w, h));
    bg.to_frame[1] = synth::Affine::translate(5, -4) *
                     synth::Affine::rotate_scale(0.05, 1.04, (w - 1) / 2.0, (h - 1) / 2.0);
    sc.layers.push_back(bg);
    r = synth::render(sc);
  }
  Sample s;
  s.name = "s" + std::to_string(i);
  s.img1 = r.img1;
  s.img2 = r.img2;
  s.flow = r.flow;
  s.occ = r.occ;
  s.oof = r.oof;
  if (backward) {
    s.flow_b = r.flow_b;
    s.occ_b = r.occ_b;
  }
  return s;
}

class MemoryDataset : public Dataset {
 public:
  explicit MemoryDataset(std::vector<Sample> s) : s_(std::move(s)) {}
  size_t size() const override { return s_.size(); }
  Sample get(size_t i) const override {
    if (s_.at(i).name == "corrupt") throw DataError("corrupt.flo: truncated .flo data");
    return s_.at(i);
  }
  std::string name() const override { return "memory"; }
  bool has_ground_truth() const override { return true; }

 private:
  std::vector<Sample> s_;
};

TEST(Augment, RawWindowSize) {
  AugmentConfig c;
  c.crop_w = 64;
  c.crop_h = 48;
  int rw, rh;
  raw_window_size(c, 500, 300, rw, rh);
  EXPECT_EQ(rw, 80);
  EXPECT_EQ(rh, 64);
  raw_window_size(c, 70, 50, rw, rh);
  EXPECT_EQ(rw, 70);
  EXPECT_EQ(rh, 50);
  raw_window_size(c, 40, 30, rw, rh);  // frame smaller than the crop: it gets scaled up
  EXPECT_EQ(rw, 64);
  EXPECT_EQ(rh, 48);
}

// Whatever flips and swaps were drawn, the cropped GT must still map crop 1 into raw
// window 2 by the boundary dilated warp: crop1(p) = S(raw2, p0 + p + V(p)) where visible.
TEST(Augment, BdwWarpOfRawWindowReconstructsCropUnderAllFlipsAndSwaps) {
  AugmentConfig c;
  c.crop_w = 48;
  c.crop_h = 40;
  c.jitter_enabled = false;
  c.vflip_prob = 0.5;
  int rw, rh;
  raw_window_size(c, 96, 80, rw, rh);
  int interior = 0, flips_seen = 0, swaps_seen = 0;
  for (uint64_t seed = 0; seed < 24; ++seed) {
    Sample s = synth_sample(96, 80, 1 + seed % 3, true, false);
    Rng rng(seed);
    AugmentedSample a = augment(s, c, rw, rh, rng);
    ASSERT_TRUE(a.flow && a.occ);
    ASSERT_EQ(a.raw1.w, rw);
    ASSERT_EQ(a.raw1.h, rh);
    // The crop is the window's content at p0.
    EXPECT_EQ(crop_image(a.raw1, a.p0x, a.p0y, c.crop_w, c.crop_h).data, a.crop1.data);
    EXPECT_EQ(crop_image(a.raw2, a.p0x, a.p0y, c.crop_w, c.crop_h).data, a.crop2.data);
    EXPECT_EQ(a.in1.data, a.crop1.data);  // jitter off
    interior += a.p0x == c.margin && a.p0y == c.margin;
    // Mean error of the BDW reconstruction with the flow scaled per component by (su, sv):
    // (1, 1) is the GT; (-1, 1), (1, -1) and (0, 0) are what a sign or frame bug would give.
    auto bdw_error = [&](float su, float sv) {
      double err = 0;
      size_t n = 0;
      for (int y = 0; y < c.crop_h; ++y)
        for (int x = 0; x < c.crop_w; ++x) {
          size_t i = size_t(y) * c.crop_w + x;
          if (a.occ->data[i]) continue;
          float qx = a.p0x + x + su * a.flow->u()[i], qy = a.p0y + y + sv * a.flow->v()[i];
          if (!(qx >= 0 && qx <= rw - 1 && qy >= 0 && qy <= rh - 1)) continue;
          for (int ch = 0; ch < 3; ++ch)
            err +=
                std::fabs(sample_bilinear(a.raw2.plane(ch), rw, rh, qx, qy) - a.crop1.plane(ch)[i]);
          ++n;
        }
      EXPECT_GT(n, 500u);
      return err / (3.0 * n);
    };
    const double e = bdw_error(1, 1);
    EXPECT_LT(e, 0.008) << "seed " << seed;  // observed <= 0.0052
    for (auto [su, sv] : {std::pair{-1.f, 1.f}, {1.f, -1.f}, {0.f, 0.f}})
      EXPECT_GT(bdw_error(su, sv), 3 * e) << "seed " << seed << " scale " << su << "," << sv;
    // Reconstruct the draws to make sure all branches ran.
    Rng r2(seed);
    swaps_seen += r2.bernoulli(c.swap_prob);
    flips_seen += r2.bernoulli(c.hflip_prob);
  }
  EXPECT_GT(swaps_seen, 3);
  EXPECT_GT(flips_seen, 3);
  EXPECT_GT(interior, 3);
}

TEST(Augment, HorizontalFlipNegatesU) {
  Sample s = synth_sample(64, 48, 1);
  AugmentConfig c;
  c.crop_w = 64;
  c.crop_h = 48;
  c.margin = 0;
  c.jitter_enabled = false;
  c.hflip_prob = 1;
  c.vflip_prob = 0;
  c.swap_prob = 0;
  Rng rng(1);
  AugmentedSample a = augment(s, c, 64, 48, rng);
  for (int y = 0; y < 48; y += 7)
    for (int x = 0; x < 64; x += 5) {
      size_t i = size_t(y) * 64 + x, m = size_t(y) * 64 + (63 - x);
      EXPECT_EQ(a.flow->u()[i], -s.flow->u()[m]);
      EXPECT_EQ(a.flow->v()[i], s.flow->v()[m]);
      EXPECT_EQ(a.occ->data[i], s.occ->data[m]);
      EXPECT_EQ(a.crop2.at(1, y, x), s.img2.at(1, y, 63 - x));
    }
  c.hflip_prob = 0;
  c.vflip_prob = 1;
  Rng rng2(1);
  AugmentedSample b = augment(s, c, 64, 48, rng2);
  EXPECT_EQ(b.flow->v()[0], -s.flow->v()[size_t(47) * 64]);
  EXPECT_EQ(b.flow->u()[0], s.flow->u()[size_t(47) * 64]);
}

TEST(Augment, SwapUsesBackwardFlowOrDropsGroundTruth) {
  AugmentConfig c;
  c.crop_w = 32;
  c.crop_h = 32;
  c.jitter_enabled = false;
  c.hflip_prob = c.vflip_prob = 0;
  c.swap_prob = 1;
  c.random = true;
  Rng r1(3), r2(3);
  AugmentedSample with = augment(synth_sample(48, 48, 2, true), c, 48, 48, r1);
  AugmentedSample without = augment(synth_sample(48, 48, 2, false), c, 48, 48, r2);
  ASSERT_TRUE(with.flow.has_value());
  EXPECT_FALSE(without.flow.has_value());
  EXPECT_FALSE(without.occ.has_value());
  Sample s = synth_sample(48, 48, 2);
  EXPECT_EQ(with.raw1.data, s.img2.data);  // window = whole frame, frames swapped
  EXPECT_EQ(with.flow->u()[0], s.flow_b->u()[size_t(with.p0y) * 48 + with.p0x]);
}

TEST(Augment, JitterTouchesOnlyTheNetworkInput) {
  Sample s = synth_sample(64, 64, 1);
  AugmentConfig c;
  c.crop_w = c.crop_h = 48;
  Rng rng(9);
  AugmentedSample a = augment(s, c, 64, 64, rng);
  EXPECT_NE(a.in1.data, a.crop1.data);
  EXPECT_EQ(crop_image(a.raw1, a.p0x, a.p0y, 48, 48).data, a.crop1.data);
  for (float v : a.in1.data) ASSERT_TRUE(v >= 0.f && v <= 1.f);
  // Zero-strength jitter is the identity (up to the YIQ round trip).
  Image x = a.crop1, y = a.crop2;
  ColorJitter none{0, 0, 0, 0, 0};
  apply_color_jitter(x, y, none, rng);
  for (size_t i = 0; i < x.data.size(); ++i) ASSERT_NEAR(x.data[i], a.crop1.data[i], 2e-3);
  // Brightness alone scales both frames by the same gain.
  ColorJitter bright{0.5, 0, 0, 0, 0};
  Image p = a.crop1, q = a.crop2;
  apply_color_jitter(p, q, bright, rng);
  double g1 = 0, g2 = 0, s1 = 0, s2 = 0;
  for (size_t i = 0; i < p.data.size(); ++i) {
    g1 += p.data[i], s1 += a.crop1.data[i], g2 += q.data[i], s2 += a.crop2.data[i];
  }
  EXPECT_NEAR(g1 / s1, g2 / s2, 0.03);
}

TEST(Augment, SmallFramesAreScaledUpToTheWindow) {
  Sample s = synth_sample(40, 30, 1);
  AugmentConfig c;
  c.crop_w = 48;
  c.crop_h = 32;
  c.jitter_enabled = false;
  c.random = false;
  int rw, rh;
  raw_window_size(c, 40, 30, rw, rh);
  Rng rng(0);
  AugmentedSample a = augment(s, c, rw, rh, rng);
  EXPECT_EQ(a.crop1.w, 48);
  EXPECT_EQ(a.raw1.w, 48);
  // resize_sample scales flow values with the frame: 40 -> 60 px wide multiplies u by 1.5.
  Sample big = resize_sample(s, 60, 45);
  EXPECT_FLOAT_EQ(big.flow->u()[0] / 1.5f, s.flow->u()[0]);
}

std::shared_ptr<const Dataset> memory_set(int n) {
  std::vector<Sample> v;
  for (int i = 0; i < n; ++i) v.push_back(synth_sample(56, 44, uint64_t(i)));
  return std::make_shared<MemoryDataset>(std::move(v));
}

TEST(Loader, BitIdenticalAcrossThreadCounts) {
  auto ds = memory_set(7);
  LoaderConfig c;
  c.batch = 3;
  c.seed = 42;
  c.augment.crop_w = 40;
  c.augment.crop_h = 32;
  std::vector<TrainBatch> ref;
  {
    c.threads = 0;
    Loader l(ds, c);
    EXPECT_EQ(l.batches_per_epoch(), 2u);
    EXPECT_EQ(l.raw_w(), 56);
    EXPECT_EQ(l.raw_h(), 44);
    for (int i = 0; i < 5; ++i) ref.push_back(l.next());  // crosses two epoch boundaries
  }
  for (int threads : {1, 3}) {
    c.threads = threads;
    c.queue_depth = 2;
    Loader l(ds, c);
    for (int i = 0; i < 5; ++i) {
      TrainBatch b = l.next();
      EXPECT_EQ(b.step, uint64_t(i));
      EXPECT_EQ(b.img1, ref[i].img1) << threads << " threads, batch " << i;
      EXPECT_EQ(b.crop2, ref[i].crop2);
      EXPECT_EQ(b.raw1, ref[i].raw1);
      EXPECT_EQ(b.p0, ref[i].p0);
      EXPECT_EQ(b.flow, ref[i].flow);
      EXPECT_EQ(b.names, ref[i].names);
    }
  }
  EXPECT_EQ(ref[2].epoch, 1u);
  // Epochs reshuffle, and a different seed gives different batches.
  EXPECT_NE(ref[0].names, ref[2].names);
  c.seed = 43;
  c.threads = 2;
  Loader other(ds, c);
  EXPECT_NE(other.next().img1, ref[0].img1);
  // Resuming at a step reproduces the stream from there.
  c.seed = 42;
  Loader resumed(ds, c, 3);
  EXPECT_EQ(resumed.next().img1, ref[3].img1);
}

TEST(Loader, BatchLayout) {
  auto ds = memory_set(4);
  LoaderConfig c;
  c.batch = 2;
  c.threads = 2;
  c.augment.crop_w = 32;
  c.augment.crop_h = 24;
  Loader l(ds, c);
  TrainBatch b = l.next();
  EXPECT_EQ(b.n, 2);
  EXPECT_EQ(b.rw, 48);  // 32 + 2 * 8
  EXPECT_EQ(b.rh, 40);
  EXPECT_EQ(b.img1.size(), size_t(2 * 3 * 24 * 32));
  EXPECT_EQ(b.raw2.size(), size_t(2 * 3 * 40 * 48));
  EXPECT_EQ(b.p0.size(), 4u);
  ASSERT_TRUE(b.has_flow);
  EXPECT_EQ(b.flow.size(), size_t(2 * 2 * 24 * 32));
  EXPECT_EQ(b.valid.size(), size_t(2 * 24 * 32));
  for (int k = 0; k < 2; ++k) {
    EXPECT_GE(b.p0[2 * k], 0.f);
    EXPECT_LE(b.p0[2 * k], 16.f);
  }
}

TEST(Loader, WorkerErrorsReachTheCaller) {
  std::vector<Sample> v;
  for (int i = 0; i < 4; ++i) v.push_back(synth_sample(40, 40, uint64_t(i)));
  v[2].name = "corrupt";
  auto ds = std::make_shared<MemoryDataset>(std::move(v));
  LoaderConfig c;
  c.batch = 4;
  c.threads = 2;
  c.augment.crop_w = c.augment.crop_h = 32;
  c.raw_w = c.raw_h = 40;
  Loader l(ds, c);
  EXPECT_THROW(l.next(), DataError);
}

}  // namespace

// A dataset whose sample `bad` throws DataError and whose sample `stuck` blocks until
// released (a read that never returns).
class FaultyDataset : public Dataset {
 public:
  FaultyDataset(std::shared_ptr<const Dataset> ds, size_t bad, size_t stuck = size_t(-1))
      : ds_(std::move(ds)), bad_(bad), stuck_(stuck) {}
  size_t size() const override { return ds_->size(); }
  Sample get(size_t i) const override {
    if (i == bad_) throw DataError("sample " + std::to_string(i) + " is corrupt");
    if (i == stuck_)
      while (!released) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return ds_->get(i);
  }
  std::string name() const override { return "faulty"; }
  bool has_ground_truth() const override { return true; }
  mutable std::atomic<bool> released{false};

 private:
  std::shared_ptr<const Dataset> ds_;
  size_t bad_, stuck_;
};

TEST(Loader, StartsAtAnyStepWithoutOverflow) {
  // A negative checkpoint step once arrived here as 2^64 - 3: the queue bound overflowed
  // and every thread waited forever.
  auto ds = memory_set(4);
  LoaderConfig c;
  c.batch = 2;
  c.threads = 2;
  c.augment.crop_w = 32;
  c.augment.crop_h = 24;
  Loader l(ds, c, ~uint64_t(0) - 2);
  EXPECT_EQ(l.next().step, ~uint64_t(0) - 2);
}

TEST(Loader, ABadSampleFailsItsBatchOrIsReplaced) {
  auto base = memory_set(4);
  LoaderConfig c;
  c.batch = 4;
  c.threads = 1;
  c.augment.crop_w = 32;
  c.augment.crop_h = 24;
  {
    Loader l(std::make_shared<FaultyDataset>(base, 2), c);
    EXPECT_THROW(l.next(), DataError);
  }
  c.skip_bad_samples = true;
  Loader l(std::make_shared<FaultyDataset>(base, 2), c);
  TrainBatch b = l.next();
  EXPECT_EQ(b.n, 4);
  ASSERT_EQ(b.skipped.size(), 1u);
  EXPECT_NE(b.skipped[0].find("sample 2 is corrupt"), std::string::npos);
  // Deterministic: the same replacement with another thread count.
  c.threads = 0;
  Loader again(std::make_shared<FaultyDataset>(base, 2), c);
  EXPECT_EQ(again.next().img1, b.img1);
}

TEST(Loader, AStuckReadDoesNotHoldTheCallerForever) {
  auto faulty = std::make_shared<FaultyDataset>(memory_set(4), size_t(-1), 0);
  std::atomic<bool> stop{false};
  LoaderConfig c;
  c.batch = 4;
  c.threads = 1;
  c.shuffle = false;
  c.raw_w = 48;  // no first-sample probe (it would block the constructor)
  c.raw_h = 40;
  c.augment.crop_w = 32;
  c.augment.crop_h = 24;
  c.interrupted = [&] { return stop.load(); };
  Loader l(faulty, c);
  std::thread signal([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    stop = true;
  });
  EXPECT_THROW(l.next(), LoaderInterrupted);
  signal.join();
  faulty->released = true;  // lets the worker finish so the loader can close
}

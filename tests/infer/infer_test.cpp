// FlowPredictor and `occflow infer` with a tiny random-initialised checkpoint: padding to a
// multiple of 64 and cropping back give the same flow as the network run on a host-padded
// input; the occlusion mask is SPEC §3 on the output flows; graphs are rebuilt only when the
// size changes; the CLI writes every output at the input size, handles frame folders and
// videos, and reports bad inputs clearly.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/videoio.hpp>

#include "data/dataset.h"
#include "data/flo_io.h"
#include "data/flow_ops.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "data/metrics.h"
#include "data/synth/generator.h"
#include "engine/graph/graph.h"
#include "net/inference.h"
#include "net/model.h"
#include "net/model_checkpoint.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"
#include "train/validator.h"

namespace occ {

namespace testing {

const std::filesystem::path& tiny_checkpoint() {
  static std::filesystem::path p = [] {
    std::filesystem::path dir = temp_dir("infer-ckpt");
    write_tiny_checkpoint(dir / "tiny.safetensors");
    return dir / "tiny.safetensors";
  }();
  return p;
}

}  // namespace testing

namespace {

namespace fs = std::filesystem;
using testing::q;
using testing::run_occflow;

// A smooth texture shifted by (dx, dy) px, so the pair has some structure.
data::Image texture(int w, int h, float dx, float dy) {
  data::Image img(w, h);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        float X = float(x) - dx, Y = float(y) - dy;
        img.at(c, y, x) = 0.5f + 0.4f * std::sin(0.31f * X + 0.7f * c) * std::cos(0.23f * Y - c);
      }
  return img;
}

const fs::path& checkpoint() {
  return testing::tiny_checkpoint();
}

// The network run directly on a host-padded input (replicate right / bottom), cropped.
std::vector<float> reference_flow(const data::Image& a, const data::Image& b) {
  const int H = net::FlowPredictor::padded_size(a.h), W = net::FlowPredictor::padded_size(a.w);
  Graph g(testing::context());
  net::OccInpFlow model(testing::tiny_config());
  Value img = g.input("images", {2, 3, H, W});
  net::ModelOutputs out = model.forward(g, img, {true});
  g.keep(out.flow, "flow");
  g.compile();
  net::load_model_checkpoint(checkpoint(), g, false);
  std::vector<float> in;
  for (const data::Image* im : {&a, &b})
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
          in.push_back(im->at(c, std::min(y, a.h - 1), std::min(x, a.w - 1)));
  g.upload("images", in);
  g.run();
  std::vector<float> f = g.read("flow"), res;  // [V_f; V_b] padded
  for (int k = 0; k < 2; ++k)
    for (int c = 0; c < 2; ++c)
      for (int y = 0; y < a.h; ++y)
        for (int x = 0; x < a.w; ++x) res.push_back(f[((size_t(k) * 2 + c) * H + y) * W + x]);
  return res;
}

// SPEC §3 on the CPU: M_f(p) = |V_f + Vb~| > a1 (|V_f| + |Vb~|) + a2, Vb~ = W(V_b, V_f).
// -1 where the comparison is within 1e-4 of the threshold (float rounding may go either way).
std::vector<int> reference_mask(const std::vector<float>& f, const std::vector<float>& b, int w,
                                int h, float a1, float a2) {
  std::vector<int> m(size_t(w) * h);
  const size_t np = m.size();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      size_t i = size_t(y) * w + x;
      float u = f[i], v = f[np + i];
      float qx = float(x) + u, qy = float(y) + v;
      float bu = data::sample_bilinear(b.data(), w, h, qx, qy);
      float bv = data::sample_bilinear(b.data() + np, w, h, qx, qy);
      double lhs = std::hypot(double(u) + bu, double(v) + bv);
      double rhs =
          a1 * (std::hypot(double(u), double(v)) + std::hypot(double(bu), double(bv))) + a2;
      m[i] = std::fabs(lhs - rhs) < 1e-4 ? -1 : lhs > rhs ? 1 : 0;
    }
  return m;
}

// The 70 x 50 test pair (written as PNGs by the CLI tests, so rounded to 8 bits here too)
// and its prediction with backward flow: one network run shared by several tests
// (lavapipe runs even the tiny network slowly).
struct Pair70 {
  data::Image a, b;
  net::FlowPrediction p;
  int padded_w = 0, padded_h = 0;
};
const Pair70& pair70() {
  static Pair70 r = [] {
    Pair70 x;
    fs::path dir = testing::temp_dir("infer-pair");
    data::write_image(dir / "a.png", texture(70, 50, 0, 0));
    data::write_image(dir / "b.png", texture(70, 50, 1.5f, 0.5f));
    x.a = data::read_image(dir / "a.png");
    x.b = data::read_image(dir / "b.png");
    net::FlowPredictor pred(testing::context(), checkpoint());
    EXPECT_TRUE(pred.refine());  // nothing stored: refinement on
    x.p = pred.predict({70, 50, x.a.data.data()}, {70, 50, x.b.data.data()},
                       net::Outputs::kBothDirections);
    x.padded_w = pred.padded_w();
    x.padded_h = pred.padded_h();
    return x;
  }();
  return r;
}

TEST(FlowPredictor, PaddingAndCropMatchTheNetworkOnAHostPaddedInput) {
  const Pair70& x = pair70();
  const net::FlowPrediction& p = x.p;
  EXPECT_EQ(x.padded_w, 128);
  EXPECT_EQ(x.padded_h, 64);
  ASSERT_EQ(p.w, 70);
  ASSERT_EQ(p.h, 50);
  ASSERT_EQ(p.flow.size(), 2u * 70 * 50);
  ASSERT_EQ(p.flow_b.size(), 2u * 70 * 50);
  std::vector<float> ref = reference_flow(x.a, x.b);
  double worst = 0, mag = 0;
  for (size_t i = 0; i < p.flow.size(); ++i) {
    worst = std::max(worst, double(std::fabs(p.flow[i] - ref[i])));
    worst = std::max(worst, double(std::fabs(p.flow_b[i] - ref[p.flow.size() + i])));
    mag = std::max(mag, double(std::fabs(ref[i])));
  }
  EXPECT_LE(worst, 1e-5) << "max |flow| " << mag;
  EXPECT_GT(mag, 0.0);
}

TEST(FlowPredictor, OcclusionMaskIsTheForwardBackwardCheckOfTheOutputFlows) {
  const net::FlowPrediction& p = pair70().p;
  std::vector<int> mf = reference_mask(p.flow, p.flow_b, 70, 50, 0.05f, 0.5f);
  std::vector<int> mb = reference_mask(p.flow_b, p.flow, 70, 50, 0.05f, 0.5f);
  size_t checked = 0, occluded = 0, visible = 0;
  for (size_t i = 0; i < mf.size(); ++i) {
    if (mf[i] >= 0) {
      EXPECT_EQ(int(p.occ[i]), mf[i]) << "M_f pixel " << i;
      ++checked;
      (mf[i] ? occluded : visible)++;
    }
    if (mb[i] >= 0) {
      EXPECT_EQ(int(p.occ_b[i]), mb[i]) << "M_b pixel " << i;
    }
  }
  EXPECT_GT(checked, mf.size() * 9 / 10);
  // A random network's flows disagree in places: both classes occur, so the check bites.
  EXPECT_GT(occluded, 0u);
  EXPECT_GT(visible, 0u);
}

TEST(FlowPredictor, RebuildsOnlyWhenTheSizeChanges) {
  // Small sizes (one 64 x 64 network input) keep this quick.
  data::Image a = texture(20, 10, 0, 0), b = texture(20, 10, 1, 0);
  data::Image c = texture(64, 64, 0, 0), d = texture(64, 64, 1, 0);
  net::FlowPredictor pred(testing::context(), checkpoint());
  auto v = [](const data::Image& i) { return net::ImageView{i.w, i.h, i.data.data()}; };
  net::FlowPrediction p1 = pred.predict(v(a), v(b));
  net::FlowPrediction p2 = pred.predict(v(a), v(b));
  EXPECT_EQ(pred.builds(), 1);
  EXPECT_EQ(p1.flow, p2.flow);
  EXPECT_EQ(p1.flow.size(), 2u * 20 * 10);
  EXPECT_TRUE(p1.flow_b.empty());  // not asked for
  pred.predict(v(c), v(d));        // a multiple of 64 already: no padding
  EXPECT_EQ(pred.builds(), 2);
  EXPECT_EQ(pred.padded_w(), 64);
  // A batch of two pairs equals the pairs one by one.
  std::vector<net::FlowPrediction> bp = pred.predict_batch({v(a), v(b)}, {v(b), v(a)});
  EXPECT_EQ(pred.builds(), 3);
  ASSERT_EQ(bp.size(), 2u);
  for (size_t i = 0; i < p1.flow.size(); ++i) ASSERT_NEAR(bp[0].flow[i], p1.flow[i], 1e-5);
  EXPECT_THROW(pred.predict(v(a), v(c)), std::invalid_argument);
}

TEST(FlowPredictor, TheForwardDirectionAloneGivesTheSameFlow) {
  // Without refinement, a flow-only prediction decodes the forward direction alone: the
  // same V_f bit for bit as both directions, at an odd size, a batch of 2 and in tiles.
  data::Image a = texture(70, 50, 0, 0), b = texture(70, 50, 1.5f, 0.5f);
  auto v = [](const data::Image& i) { return net::ImageView{i.w, i.h, i.data.data()}; };
  net::FlowPredictor pred(testing::context(), checkpoint());
  pred.set_refine(false);
  const net::FlowPrediction both = pred.predict(v(a), v(b), net::Outputs::kBothDirections);
  const net::FlowPrediction mask = pred.predict(v(a), v(b), net::Outputs::kFlowAndMask);
  EXPECT_EQ(pred.builds(), 1);  // both decode both directions: one graph
  const net::FlowPrediction alone = pred.predict(v(a), v(b));
  EXPECT_EQ(pred.builds(), 2);
  ASSERT_EQ(alone.flow.size(), 2u * 70 * 50);
  EXPECT_EQ(alone.flow, both.flow);
  EXPECT_EQ(mask.flow, both.flow);
  EXPECT_EQ(mask.occ, both.occ);
  EXPECT_EQ(mask.occ.size(), 70u * 50);
  EXPECT_TRUE(mask.flow_b.empty());
  EXPECT_TRUE(alone.occ.empty() && alone.flow_b.empty() && alone.occ_b.empty());
  std::vector<net::FlowPrediction> batch = pred.predict_batch({v(a), v(b)}, {v(b), v(a)});
  std::vector<net::FlowPrediction> batch_both =
      pred.predict_batch({v(a), v(b)}, {v(b), v(a)}, net::Outputs::kBothDirections);
  ASSERT_EQ(batch.size(), 2u);
  for (int i = 0; i < 2; ++i) EXPECT_EQ(batch[i].flow, batch_both[i].flow) << "pair " << i;
  // With refinement on, the masks need V_b: both directions run whatever is asked.
  pred.set_refine(true);
  const net::FlowPrediction refined = pred.predict(v(a), v(b));
  EXPECT_TRUE(refined.occ.empty());
  EXPECT_EQ(refined.flow, pred.predict(v(a), v(b), net::Outputs::kBothDirections).flow);
  // Tiled (a budget of one 64 x 64 input per tile).
  net::PredictorOptions po;
  po.refine = false;
  po.tiles.max_pixels = 64 * 64;
  po.tiles.overlap = 16;
  net::FlowPredictor tiled(testing::context(), checkpoint(), po);
  const net::FlowPrediction t1 = tiled.predict(v(a), v(b));
  const net::FlowPrediction t2 = tiled.predict(v(a), v(b), net::Outputs::kFlowAndMask);
  EXPECT_GT(tiled.last_tiles(), 1);
  EXPECT_EQ(t1.flow, t2.flow);
  EXPECT_TRUE(t1.occ.empty());
  EXPECT_EQ(t2.occ.size(), 70u * 50);
}

TEST(FlowPredictor, WeightsFromALiveGraphAsInValidation) {
  // The validator is a FlowPredictor fed from the training graph: on the same weights it
  // gives the checkpoint predictor's flows and EPE exactly, at an odd size (70 x 50).
  Graph g(testing::context());
  net::OccInpFlow model(testing::tiny_config());
  model.forward(g, g.input("images", {2, 3, 64, 64}), {true});
  g.compile();
  model.initialize(g, testing::kTinySeed);  // the tiny checkpoint's seed
  auto dir = testing::temp_dir("validator");
  data::synth::SynthConfig sc;
  sc.w = 70;
  sc.h = 50;
  sc.val_fraction = 0;
  data::synth::write_synth_dataset(dir, 2, sc, 3);
  std::shared_ptr<const data::Dataset> ds = data::open_dataset("synth", dir);
  train::Validator val(testing::context(), model.config(), ds, 0.05f, 0.5f);
  train::ValidationResult r = val.run(g, true);
  net::FlowPredictor pred(testing::context(), checkpoint());
  data::MetricsAccumulator acc;
  for (size_t i = 0; i < ds->size(); ++i) {
    data::Sample s = ds->get(i);
    net::FlowPrediction p =
        pred.predict({70, 50, s.img1.data.data()}, {70, 50, s.img2.data.data()});
    EXPECT_EQ(val.predict(s.img1, s.img2).data, p.flow) << "pair " << i;
    data::FlowField est(70, 50);
    est.data = p.flow;
    acc.add(est, *s.flow, s.occ ? &*s.occ : nullptr);
  }
  EXPECT_EQ(r.pairs, 2u);
  EXPECT_EQ(r.metrics.epe, acc.result().epe);
  EXPECT_GT(r.zero.epe, 0.0);
  // Without weights there is nothing to predict with: a clear error, not zeros.
  net::FlowPredictor bare(testing::context(), model.config());
  EXPECT_THROW(
      bare.predict({70, 50, ds->get(0).img1.data.data()}, {70, 50, ds->get(0).img2.data.data()}),
      std::logic_error);
}

TEST(FlowPredictor, StoredRefineAndMissingFilesAreHonoured) {
  EXPECT_THROW(net::FlowPredictor(testing::context(), "/nonexistent/x.safetensors"), FileError);
  // "refine" in the metadata (a stage-1 checkpoint) switches the refinement blocks off.
  fs::path dir = testing::temp_dir("infer-refine");
  Graph g(testing::context());
  net::OccInpFlow model(testing::tiny_config());
  model.forward(g, g.input("images", {2, 3, 64, 64}), {false});
  g.compile();
  model.initialize(g, 1);
  net::save_model_checkpoint(dir / "s1.safetensors", g, model.config(), {{"refine", "false"}},
                             false);
  net::FlowPredictor pred(testing::context(), dir / "s1.safetensors");
  EXPECT_FALSE(pred.refine());
  net::PredictorOptions po;
  po.refine = true;
  EXPECT_TRUE(net::FlowPredictor(testing::context(), dir / "s1.safetensors", po).refine());
}

// ---- the CLI

class InferCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = testing::temp_dir("infer-cli");
    ckpt = checkpoint();
    data::write_image(dir / "a.png", texture(70, 50, 0, 0));
    data::write_image(dir / "b.png", texture(70, 50, 1.5f, 0.5f));
  }
  fs::path dir, ckpt;
};

TEST_F(InferCli, APairWritesEveryOutputAtTheInputSize) {
  testing::CliResult r = run_occflow(
      fmt::format("infer --model {} {} {} -o {} --png {} --kitti {} --occ {} --backward {}",
                  q(ckpt), q(dir / "a.png"), q(dir / "b.png"), q(dir / "f.flo"), q(dir / "f.png"),
                  q(dir / "k.png"), q(dir / "occ.png"), q(dir / "fb.flo")),
      dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("network input 128x64"), std::string::npos) << r.out;
  data::FlowField f = data::read_flo(dir / "f.flo"), fb = data::read_flo(dir / "fb.flo");
  data::FlowField k = data::read_kitti_flow(dir / "k.png");
  data::Image png = data::read_image(dir / "f.png");
  data::Mask occ = data::read_mask(dir / "occ.png");
  for (auto [w, h] :
       {std::pair{f.w, f.h}, {fb.w, fb.h}, {k.w, k.h}, {png.w, png.h}, {occ.w, occ.h}}) {
    EXPECT_EQ(w, 70);
    EXPECT_EQ(h, 50);
  }
  // The same flow as the library on the same device, and the KITTI PNG to 1/64 px.
  const net::FlowPrediction& p = pair70().p;
  for (size_t i = 0; i < p.flow.size(); ++i) {
    ASSERT_NEAR(f.data[i], p.flow[i], 1e-5);
    ASSERT_NEAR(fb.data[i], p.flow_b[i], 1e-5);
    ASSERT_NEAR(k.data[i], p.flow[i], 0.5 / 64 + 1e-6);
  }
  for (size_t i = 0; i < p.occ.size(); ++i) ASSERT_EQ(occ.data[i], p.occ[i]);
}

TEST_F(InferCli, AFrameFolderAndAVideo) {
  fs::create_directories(dir / "frames");
  for (int i = 0; i < 3; ++i)
    data::write_image(dir / "frames" / fmt::format("f{:03d}.png", i), texture(40, 24, 1.0f * i, 0));
  testing::CliResult r =
      run_occflow(fmt::format("infer --model {} --frames {} --out {} --out-video {}", q(ckpt),
                              q(dir / "frames"), q(dir / "out"), q(dir / "flows.avi")),
                  dir);
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* s : {"f000", "f001"}) {
    EXPECT_EQ(data::read_flo(dir / "out" / (std::string(s) + ".flo")).w, 40) << s;
    EXPECT_EQ(data::read_image(dir / "out" / (std::string(s) + ".png")).h, 24) << s;
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "f002.flo"));
  EXPECT_NE(r.out.find("2/2 pairs"), std::string::npos) << r.out;  // the progress bar

  // A video of the same frames (MJPG), stride 2: one pair.
  {
    cv::VideoWriter vw((dir / "in.avi").string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                       cv::Size(40, 24));
    ASSERT_TRUE(vw.isOpened());
    for (int i = 0; i < 3; ++i) vw.write(data::image_to_bgr8(texture(40, 24, 1.0f * i, 0)));
  }
  r = run_occflow(fmt::format("infer --model {} --video {} --stride 2 --out {} --out-video {}",
                              q(ckpt), q(dir / "in.avi"), q(dir / "vout"), q(dir / "v.avi")),
                  dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(data::read_flo(dir / "vout" / "000000.flo").w, 40);
  EXPECT_FALSE(fs::exists(dir / "vout" / "000001.flo"));
  cv::VideoCapture cap((dir / "v.avi").string());
  ASSERT_TRUE(cap.isOpened());
  cv::Mat m;
  ASSERT_TRUE(cap.read(m));
  EXPECT_EQ(m.cols, 40);
  EXPECT_EQ(m.rows, 24);
  EXPECT_FALSE(cap.read(m));  // one pair, one frame
}

TEST_F(InferCli, BadInputsAreClearErrors) {
  auto expect_error = [&](const std::string& args, const std::string& names) {
    testing::CliResult r = run_occflow("infer " + args, dir);
    EXPECT_EQ(r.code, 1) << args << "\n" << r.out;  // an error exit, not a crash
    EXPECT_NE(r.out.find("occflow: error:"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(names), std::string::npos) << "want '" << names << "' in\n" << r.out;
  };
  const std::string ab = q(dir / "a.png") + " " + q(dir / "b.png");
  expect_error("--model " + q(dir / "nope.safetensors") + " " + ab, "nope.safetensors");
  // A file that is not a checkpoint.
  expect_error("--model " + q(dir / "a.png") + " " + ab + " -o " + q(dir / "x.flo"), "a.png");
  // Unreadable / missing images.
  { std::ofstream(dir / "junk.png") << "not a png"; }
  expect_error("--model " + q(ckpt) + " " + q(dir / "junk.png") + " " + q(dir / "b.png"),
               "junk.png");
  expect_error("--model " + q(ckpt) + " " + q(dir / "a.png") + " " + q(dir / "missing.png"),
               "missing.png");
  // Mismatched sizes: both files named.
  data::write_image(dir / "small.png", texture(64, 50, 0, 0));
  expect_error("--model " + q(ckpt) + " " + q(dir / "a.png") + " " + q(dir / "small.png"),
               "small.png");
  fs::create_directories(dir / "mixed");
  data::write_image(dir / "mixed/0.png", texture(70, 50, 0, 0));
  data::write_image(dir / "mixed/1.png", texture(64, 50, 0, 0));
  expect_error("--model " + q(ckpt) + " --frames " + q(dir / "mixed") + " --out " + q(dir / "mo"),
               "1.png");
  expect_error("--model " + q(ckpt) + " --frames " + q(dir / "mixed"), "--out");
  expect_error("--model " + q(ckpt) + " --video " + q(dir / "none.avi") + " --out " + q(dir / "o"),
               "none.avi");
  EXPECT_FALSE(fs::exists(dir / "x.flo"));
}

}  // namespace
}  // namespace occ

// The shipped model (models/default.safetensors, scripts/train_default_model.sh): weights
// only and small, used by infer / eval / render when no --model is given, sane on a real
// frame at its full size, and still better than Farneback on a real pair: the test that
// fails when real-image quality breaks. Tiled inference against untiled on the same pair.
#include <gtest/gtest.h>

#include <cmath>

#include "data/dataset.h"
#include "data/image_io.h"
#include "data/metrics.h"
#include "engine/io/safetensors.h"
#include "net/inference.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"

namespace occ {
namespace {
namespace fs = std::filesystem;
using testing::q;
using testing::run_occflow;

class DefaultModel : public ::testing::Test {
 protected:
  void SetUp() override { dir = testing::temp_dir("default-model"); }
  fs::path dir;
};

TEST_F(DefaultModel, IsShippedSmallAndWeightsOnly) {
  const fs::path m = testing::shipped_model();
  ASSERT_TRUE(fs::is_regular_file(m)) << m;
  EXPECT_LT(fs::file_size(m), 25u << 20);
  const StFile f = read_safetensors(m);
  for (const StTensor& t : f.tensors) EXPECT_NE(t.name.rfind("adam.", 0), 0u) << t.name;
  EXPECT_EQ(f.metadata.count("config"), 1u);
  ASSERT_EQ(f.metadata.count("refine"), 1u);
  EXPECT_EQ(f.metadata.at("refine"), "false");  // stage 1 only: the block is untrained
}

TEST_F(DefaultModel, InferEvalAndRenderUseItAndSaySo) {
  data::Image a(70, 50), b(70, 50);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < 50; ++y)
      for (int x = 0; x < 70; ++x) {
        a.at(c, y, x) = 0.5f + 0.4f * std::sin(0.3f * x + 0.2f * y + c);
        b.at(c, y, x) = 0.5f + 0.4f * std::sin(0.3f * (x - 2) + 0.2f * y + c);
      }
  data::write_image(dir / "a.png", a);
  data::write_image(dir / "b.png", b);
  const std::string ab = q(dir / "a.png") + " " + q(dir / "b.png");
  testing::CliResult r = run_occflow("infer " + ab + " -o " + q(dir / "f.flo"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("default.safetensors (the default"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "f.flo"));
  r = run_occflow("render " + ab + " -o " + q(dir / "r.png"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("(the default"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "r_panel.png"));
  // A flow file takes no --model; two frames with a missing one name it.
  r = run_occflow("render " + q(dir / "f.flo") + " -o " + q(dir / "x.png") + " --model m", dir);
  EXPECT_EQ(r.code, 1) << r.out;
  r = run_occflow("render " + ab + " -o " + q(dir / "x.png") + " --model " + q(dir / "nope"), dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("nope"), std::string::npos) << r.out;
}

nlohmann::json eval_json(const std::string& kind, const fs::path& root, const fs::path& dir) {
  testing::CliResult r =
      run_occflow("eval --dataset " + kind + " --root " + q(root) +
                      " --model default --method farneback --json " + q(dir / "e.json"),
                  dir);
  EXPECT_EQ(r.code, 0) << r.out;
  return testing::read_json(dir / "e.json");
}

// KITTI 2015's pair at its full 1242 x 375, through `occflow eval` with the default model:
// finite and below zero flow.
TEST_F(DefaultModel, IsSaneOnKitti2015AtFullSize) {
  OCCFLOW_REQUIRE_DATA("kitti2015");
  const nlohmann::json j = eval_json("kitti2015", testing::shared_data_dir() / "kitti2015", dir);
  ASSERT_EQ(j.size(), 2u);
  const double epe = j[0]["overall"]["epe"], zero = j[0]["overall"]["zero_epe"];
  std::printf("KITTI 2015 000010 (1242 x 375): model EPE %.3f, Farneback %.3f, zero %.3f\n", epe,
              j[1]["overall"]["epe"].get<double>(), zero);
  ASSERT_TRUE(std::isfinite(epe));
  EXPECT_LT(epe, zero);
}

// The test that fails when real-image quality breaks: on KITTI 2012's pair the shipped model
// stays below Farneback in EPE and in Fl-all (1.50 px / 9.1 % against 3.89 / 25.7 % when
// shipped).
TEST_F(DefaultModel, BeatsFarnebackOnKitti2012) {
  OCCFLOW_REQUIRE_DATA("kitti2012");
  const nlohmann::json j = eval_json("kitti2012", testing::shared_data_dir() / "kitti2012", dir);
  ASSERT_EQ(j.size(), 2u);
  const double epe = j[0]["overall"]["epe"], fb = j[1]["overall"]["epe"];
  const double fl = j[0]["overall"]["fl_all"], fb_fl = j[1]["overall"]["fl_all"];
  std::printf("KITTI 2012 000045: model EPE %.3f (Fl %.2f %%), Farneback %.3f (Fl %.2f %%)\n", epe,
              fl, fb, fb_fl);
  EXPECT_LT(epe, fb);
  EXPECT_LT(fl, fb_fl);
}

// Tiles blended across their overlaps agree with the whole frame: the seams do not show.
TEST_F(DefaultModel, TiledPredictionMatchesTheWholeFrame) {
  OCCFLOW_REQUIRE_DATA("kitti2015");
  const fs::path root = testing::shared_data_dir() / "kitti2015";
  auto ds = data::open_dataset("kitti2015", root);
  const data::Sample s = ds->get(0);
  net::PredictorOptions whole;
  net::FlowPredictor a(testing::context(), testing::shipped_model(), whole);
  const net::FlowPrediction pa =
      a.predict({s.img1.w, s.img1.h, s.img1.data.data()}, {s.img2.w, s.img2.h, s.img2.data.data()});
  net::PredictorOptions tiled;
  tiled.tiles.max_pixels = 768 * 384;  // 1242 x 375 in 2 tiles of 704 x 375 (padded 704 x 384)
  net::FlowPredictor b(testing::context(), testing::shipped_model(), tiled);
  const net::FlowPrediction pb =
      b.predict({s.img1.w, s.img1.h, s.img1.data.data()}, {s.img2.w, s.img2.h, s.img2.data.data()});
  ASSERT_GT(b.last_tiles(), 1);
  data::FlowField fa(pa.w, pa.h), fb(pb.w, pb.h);
  fa.data = pa.flow;
  fb.data = pb.flow;
  const data::FlowMetrics between = data::evaluate_flow(fb, fa);
  const data::FlowMetrics ea = data::evaluate_flow(fa, *s.flow),
                          eb = data::evaluate_flow(fb, *s.flow);
  std::printf("tiled vs whole: %d tiles, mean difference %.3f px; EPE whole %.3f, tiled %.3f\n",
              b.last_tiles(), between.epe, ea.epe, eb.epe);
  EXPECT_LT(between.epe, 0.5);
  EXPECT_LT(eb.epe, ea.epe * 1.1);
}

}  // namespace
}  // namespace occ

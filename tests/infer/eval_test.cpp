// occflow eval and the evaluation layer: ground truth scores 0, the zero-flow EPE on the
// shared real samples matches an independent computation and the data README, KITTI Fl-all
// counts on a hand-made field, DIS and Farneback beat zero flow, the JSON schema.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "data/classical.h"
#include "data/dataset.h"
#include "data/evaluation.h"
#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/kitti_png.h"
#include "data/metrics.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"

namespace occ {
namespace {

namespace fs = std::filesystem;
using testing::q;
using testing::run_occflow;

// ---- an independent zero-flow EPE: mean |gt| over valid pixels, read without data/.

double zero_epe_flo(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  float magic = 0;
  int32_t w = 0, h = 0;
  in.read(reinterpret_cast<char*>(&magic), 4);
  in.read(reinterpret_cast<char*>(&w), 4);
  in.read(reinterpret_cast<char*>(&h), 4);
  EXPECT_EQ(magic, 202021.25f) << p;
  std::vector<float> uv(size_t(w) * h * 2);
  in.read(reinterpret_cast<char*>(uv.data()), std::streamsize(uv.size() * 4));
  EXPECT_TRUE(in.good()) << p;
  double s = 0;
  size_t n = 0;
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    double u = uv[2 * i], v = uv[2 * i + 1];
    if (std::fabs(u) > 1e9 || std::fabs(v) > 1e9 || std::isnan(u) || std::isnan(v)) continue;
    s += std::sqrt(u * u + v * v);
    ++n;
  }
  return s / double(n);
}

double zero_epe_kitti(const fs::path& p) {
  cv::Mat m = cv::imread(p.string(), cv::IMREAD_UNCHANGED);  // B = valid, G = v, R = u
  EXPECT_EQ(m.type(), CV_16UC3) << p;
  double s = 0;
  size_t n = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      cv::Vec3w px = m.at<cv::Vec3w>(y, x);
      if (!px[0]) continue;
      double u = (double(px[2]) - 32768.0) / 64.0, v = (double(px[1]) - 32768.0) / 64.0;
      s += std::sqrt(u * u + v * v);
      ++n;
    }
  return s / double(n);
}

struct ZeroCase {
  const char* dataset;
  const char* sub;   // under the shared data folder: the dataset root
  const char* pair;  // a substring of the pair name
  const char* gt;    // ground truth, relative to the root
  double readme;     // the data README's figure
};

class EvalCli : public ::testing::Test {
 protected:
  void SetUp() override { dir = testing::temp_dir("eval-cli"); }
  nlohmann::json eval(const std::string& args, int want_code = 0) {
    fs::path js = dir / "out.json";
    fs::remove(js);
    testing::CliResult r = run_occflow("eval " + args + " --json " + q(js), dir);
    EXPECT_EQ(r.code, want_code) << r.out;
    last = r.out;
    return fs::exists(js) ? testing::read_json(js) : nlohmann::json();
  }
  fs::path dir;
  std::string last;
};

TEST_F(EvalCli, ZeroFlowEpeMatchesAnIndependentComputationAndTheReadme) {
  const ZeroCase cases[] = {
      {"middlebury", "middlebury", "Dimetrodon", "Dimetrodon/flow10.flo", 2.0580},
      {"middlebury", "middlebury", "RubberWhale", "RubberWhale/flow10.flo", 1.2560},
      {"sintel-clean", "sintel", "alley_1", "training/flow/alley_1/frame_0002.flo", 2.9831},
      {"kitti2015", "kitti2015", "000010", "training/flow_occ/000010_10.png", 9.0285},
      {"kitti2012", "kitti2012", "000045", "training/flow_noc/000045_10.png", 10.6539},
      {"chairs", "flyingchairs", "0000000", "0000000-gt.flo", 6.0530},
  };
  size_t ran = 0;
  for (const ZeroCase& c : cases) {
    fs::path root = testing::shared_data_dir() / c.sub;
    if (testing::shared_data_dir().empty() || !fs::exists(root / c.gt)) continue;
    ++ran;
    nlohmann::json j =
        eval(fmt::format("--dataset {} --root {} --method zero", c.dataset, q(root)));
    ASSERT_TRUE(j.is_object()) << last;
    const nlohmann::json* pair = nullptr;
    for (const auto& p : j["pairs"])
      if (p["name"].get<std::string>().find(c.pair) != std::string::npos) pair = &p;
    ASSERT_NE(pair, nullptr) << c.pair << " in " << j.dump();
    std::string ext = fs::path(c.gt).extension().string();
    double mine = ext == ".flo" ? zero_epe_flo(root / c.gt) : zero_epe_kitti(root / c.gt);
    EXPECT_NEAR((*pair)["zero_epe"].get<double>(), mine, 1e-9 * mine) << c.pair;
    EXPECT_NEAR((*pair)["epe"].get<double>(), mine, 1e-9 * mine) << c.pair;  // method zero
    EXPECT_NEAR(mine, c.readme, 5e-5) << c.pair;
    if (std::string(c.dataset).rfind("kitti", 0) == 0) {
      EXPECT_TRUE((*pair)["fl_all"].is_number());
    } else {
      EXPECT_TRUE((*pair)["fl_all"].is_null());
    }
  }
  if (!ran) GTEST_SKIP() << "shared test data not found";
}

TEST_F(EvalCli, GroundTruthGivesEpeZeroAndFlZeroOnKitti) {
  OCCFLOW_REQUIRE_DATA("kitti2015/training/flow_occ/000010_10.png");
  nlohmann::json j = eval("--dataset kitti2015 --root " +
                          q(testing::shared_data_dir() / "kitti2015") + " --method gt");
  ASSERT_TRUE(j.is_object()) << last;
  for (const auto* r : {&j["overall"], &j["pairs"][0]}) {
    EXPECT_EQ((*r)["epe"].get<double>(), 0.0);
    EXPECT_EQ((*r)["epe_noc"].get<double>(), 0.0);  // flow_noc gives KITTI 2015 a mask
    EXPECT_EQ((*r)["epe_occ"].get<double>(), 0.0);
    EXPECT_EQ((*r)["fl_all"].get<double>(), 0.0);
    EXPECT_NEAR((*r)["zero_epe"].get<double>(), 9.0285, 5e-5);
  }
  EXPECT_NE(last.find("| **overall** |"), std::string::npos) << last;  // the Markdown table
}

// A synthetic dataset written by `occflow synth`: needs no shared data; has occlusion masks.
TEST_F(EvalCli, GroundTruthAndTheJsonSchemaOnSynth) {
  testing::CliResult s =
      run_occflow("synth --out " + q(dir / "synth") + " --count 3 --size 48x64 --seed 5", dir);
  ASSERT_EQ(s.code, 0) << s.out;
  nlohmann::json j =
      eval("--dataset synth --root " + q(dir / "synth") + " --method gt --max-pairs 2");
  ASSERT_TRUE(j.is_object()) << last;
  const std::set<std::string> top = {"dataset", "method", "pairs", "overall"};
  const std::set<std::string> fields = {"epe",          "epe_noc",    "epe_occ",   "epe_oof",
                                        "epe_occ_in",   "fl_all",     "zero_epe",  "seconds",
                                        "valid_pixels", "occ_pixels", "oof_pixels"};
  std::set<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.insert(it.key());
  EXPECT_EQ(keys, top);
  EXPECT_EQ(j["dataset"], "synth");
  EXPECT_EQ(j["method"], "gt");
  ASSERT_EQ(j["pairs"].size(), 2u);  // --max-pairs
  for (const auto& p : j["pairs"]) {
    keys.clear();
    for (auto it = p.begin(); it != p.end(); ++it) keys.insert(it.key());
    std::set<std::string> want = fields;
    want.insert("name");
    EXPECT_EQ(keys, want);
    EXPECT_EQ(p["epe"].get<double>(), 0.0);
    EXPECT_TRUE(p["fl_all"].is_null());  // not KITTI
    EXPECT_GT(p["zero_epe"].get<double>(), 0.0);
    EXPECT_GE(p["seconds"].get<double>(), 0.0);
  }
  keys.clear();
  for (auto it = j["overall"].begin(); it != j["overall"].end(); ++it) keys.insert(it.key());
  EXPECT_EQ(keys, fields);
  EXPECT_EQ(j["overall"]["epe_noc"].get<double>(), 0.0);  // synth has occlusion masks
  EXPECT_EQ(j["overall"]["epe_oof"].get<double>(), 0.0);  // and out-of-frame masks
  EXPECT_EQ(j["overall"]["epe_occ_in"].get<double>(), 0.0);
  // The class counts add up: out of frame is part of occluded, both part of valid.
  size_t occ_px = 0, oof_px = 0, valid_px = 0;
  for (const auto& p : j["pairs"]) {
    occ_px += p["occ_pixels"].get<size_t>();
    oof_px += p["oof_pixels"].get<size_t>();
    valid_px += p["valid_pixels"].get<size_t>();
  }
  EXPECT_EQ(j["overall"]["occ_pixels"].get<size_t>(), occ_px);
  EXPECT_EQ(j["overall"]["oof_pixels"].get<size_t>(), oof_px);
  EXPECT_LE(oof_px, occ_px);
  EXPECT_LT(occ_px, valid_px);
}

TEST_F(EvalCli, NoOcclusionMaskGivesNulls) {
  OCCFLOW_REQUIRE_DATA("middlebury/RubberWhale/flow10.flo");
  nlohmann::json j = eval("--dataset middlebury --root " +
                          q(testing::shared_data_dir() / "middlebury") + " --method zero");
  ASSERT_TRUE(j.is_object()) << last;
  for (const auto* r : {&j["overall"], &j["pairs"][0]}) {
    EXPECT_TRUE((*r)["epe_noc"].is_null());
    EXPECT_TRUE((*r)["epe_occ"].is_null());
    EXPECT_TRUE((*r)["epe_oof"].is_null());
    EXPECT_TRUE((*r)["epe_occ_in"].is_null());
    EXPECT_TRUE((*r)["occ_pixels"].is_null());
    EXPECT_TRUE((*r)["oof_pixels"].is_null());
    EXPECT_TRUE((*r)["fl_all"].is_null());
  }
  // Overall is pixel-weighted: sum |gt| over both scenes / their valid pixels.
  data::FlowField d =
      data::read_flo(testing::shared_data_dir() / "middlebury/Dimetrodon/flow10.flo");
  data::FlowField r =
      data::read_flo(testing::shared_data_dir() / "middlebury/RubberWhale/flow10.flo");
  data::FlowMetrics md = data::zero_flow_metrics(d), mr = data::zero_flow_metrics(r);
  double want =
      (md.epe * double(md.n_valid) + mr.epe * double(mr.n_valid)) / double(md.n_valid + mr.n_valid);
  EXPECT_NEAR(j["overall"]["zero_epe"].get<double>(), want, 1e-9);
}

TEST_F(EvalCli, SeveralMethodsGiveAnArrayAndAComparisonTable) {
  testing::CliResult s =
      run_occflow("synth --out " + q(dir / "synth") + " --count 2 --size 64x64 --seed 2", dir);
  ASSERT_EQ(s.code, 0) << s.out;
  nlohmann::json j =
      eval("--dataset synth --root " + q(dir / "synth") + " --method zero,gt --method dis-fast");
  ASSERT_TRUE(j.is_array()) << last;
  ASSERT_EQ(j.size(), 3u);
  EXPECT_EQ(j[0]["method"], "zero");
  EXPECT_EQ(j[2]["method"], "dis-fast");
  EXPECT_NE(last.find("### overall on synth"), std::string::npos) << last;
}

TEST_F(EvalCli, BadArgumentsAreClearErrors) {
  testing::CliResult r =
      run_occflow("eval --dataset sintel --root /nonexistent --method zero", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("unknown dataset 'sintel'"), std::string::npos) << r.out;
  r = run_occflow("eval --dataset middlebury --root /nonexistent --method zero", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("/nonexistent"), std::string::npos) << r.out;
  r = run_occflow("eval --dataset middlebury --root /tmp --method lucas", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("unknown method 'lucas'"), std::string::npos) << r.out;
  r = run_occflow("eval --dataset middlebury --root /tmp --model " + q(dir / "missing.safetensors"),
                  dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("missing.safetensors"), std::string::npos) << r.out;
}

// The network beside a baseline: one table, "model:<file>" as the method.
TEST_F(EvalCli, AModelBesideABaseline) {
  testing::CliResult s =
      run_occflow("synth --out " + q(dir / "synth") + " --count 1 --size 40x60 --seed 4", dir);
  ASSERT_EQ(s.code, 0) << s.out;
  nlohmann::json j = eval("--dataset synth --root " + q(dir / "synth") + " --model " +
                          q(testing::tiny_checkpoint()) + " --method zero");
  ASSERT_TRUE(j.is_array()) << last;
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["method"], "model:tiny.safetensors");
  EXPECT_TRUE(std::isfinite(j[0]["overall"]["epe"].get<double>()));
  EXPECT_GT(j[0]["pairs"][0]["seconds"].get<double>(), 0.0);
  EXPECT_EQ(j[0]["overall"]["zero_epe"], j[1]["overall"]["epe"]);
}

// The contrib methods either run, or are reported as unavailable (exit 1 when alone).
TEST_F(EvalCli, ContribMethodsRunOrAreReportedUnavailable) {
  testing::CliResult s =
      run_occflow("synth --out " + q(dir / "synth") + " --count 1 --size 48x64 --seed 3", dir);
  ASSERT_EQ(s.code, 0) << s.out;
  for (const char* m : {"deepflow", "tvl1"}) {
    fs::path js = dir / "c.json";
    testing::CliResult r =
        run_occflow(fmt::format("eval --dataset synth --root {} --method {} --json {}",
                                q(dir / "synth"), m, q(js)),
                    dir);
    if (data::classical_method_available(m)) {
      EXPECT_EQ(r.code, 0) << r.out;
      nlohmann::json j = testing::read_json(js);
      EXPECT_TRUE(std::isfinite(j["overall"]["epe"].get<double>()));
    } else {
      EXPECT_EQ(r.code, 1) << r.out;
      EXPECT_NE(r.out.find("unavailable"), std::string::npos) << r.out;
      // Beside an available method it is only skipped.
      r = run_occflow(
          fmt::format("eval --dataset synth --root {} --method {},zero", q(dir / "synth"), m), dir);
      EXPECT_EQ(r.code, 0) << r.out;
    }
  }
}

// ---- the library

TEST(EvalMetrics, KittiFlCountsOnAHandMadeField) {
  // 4 x 3 pixels: each column a case of the Fl rule (EPE > 3 px AND > 5 % of |gt|).
  data::FlowField gt(4, 3), est(4, 3);
  auto set = [](data::FlowField& f, int x, int y, float u, float v) {
    f.u()[y * f.w + x] = u;
    f.v()[y * f.w + x] = v;
  };
  for (int y = 0; y < 3; ++y) {
    set(gt, 0, y, 10, 0), set(est, 0, y, 14, 0);    // EPE 4 > 3, > 0.5: outlier
    set(gt, 1, y, 100, 0), set(est, 1, y, 104, 0);  // EPE 4 > 3 but < 5: inlier
    set(gt, 2, y, 0, 2), set(est, 2, y, 0, 0);      // EPE 2 < 3: inlier
    set(gt, 3, y, 0, -30), set(est, 3, y, 3, -30);  // EPE exactly 3: inlier (strict >)
  }
  gt.valid[2 * 4 + 0] = 0;  // an invalid outlier does not count
  set(est, 0, 2, 1000, 0);
  data::Mask occ(4, 3);
  occ.at(0, 0) = occ.at(0, 1) = 1;  // occluded: one outlier, one inlier (EPE 4)
  data::FlowMetrics m = data::evaluate_flow(est, gt, &occ);
  EXPECT_EQ(m.n_valid, 11u);
  EXPECT_NEAR(m.fl_all, 100.0 * 2 / 11, 1e-12);  // column 0, rows 0 and 1
  EXPECT_EQ(m.n_occ, 2u);
  EXPECT_NEAR(m.epe_occ, 4.0, 1e-12);
  EXPECT_NEAR(m.epe, (4.0 * 2 + 4.0 * 3 + 2.0 * 3 + 3.0 * 3) / 11, 1e-12);
  EXPECT_NEAR(m.epe_noc, (4.0 * 1 + 4.0 * 2 + 2.0 * 3 + 3.0 * 3) / 9, 1e-12);
}

// Pairs of 8 x 8 frames with a constant ground truth of (1, 0); `invalid` pairs have none valid.
class ConstantPairs : public data::Dataset {
 public:
  explicit ConstantPairs(std::vector<bool> invalid) : invalid_(std::move(invalid)) {}
  size_t size() const override { return invalid_.size(); }
  data::Sample get(size_t i) const override {
    data::Sample s;
    s.name = "pair" + std::to_string(i);
    s.img1 = s.img2 = data::Image(8, 8);
    data::FlowField f(8, 8);
    for (int k = 0; k < 64; ++k) f.u()[k] = 1;
    if (invalid_[i]) std::fill(f.valid.begin(), f.valid.end(), 0);
    s.flow = f;
    return s;
  }
  std::string name() const override { return "constant"; }
  bool has_ground_truth() const override { return true; }

 private:
  std::vector<bool> invalid_;
};

TEST(EvalMetrics, NoValidPixelIsNoEpeNotAPerfectOne) {
  // An all-NaN ground truth once gave "EPE 0.0000" in the table and JSON.
  auto zero = [](const data::Sample& s) { return data::FlowField(s.img1.w, s.img1.h); };
  data::Evaluation e = data::evaluate_dataset(ConstantPairs({false, true}), "x", "zero", zero);
  EXPECT_EQ(e.empty_pairs, std::vector<std::string>{"pair1"});
  const nlohmann::json j = data::evaluation_json(e);
  EXPECT_EQ(j["pairs"][0]["epe"].get<double>(), 1.0);
  EXPECT_TRUE(j["pairs"][1]["epe"].is_null());
  EXPECT_TRUE(j["pairs"][1]["zero_epe"].is_null());
  EXPECT_EQ(j["pairs"][1]["valid_pixels"], 0);
  EXPECT_EQ(j["overall"]["epe"].get<double>(), 1.0);  // over the valid pair only
  EXPECT_NE(data::evaluation_markdown(e).find("| pair1 | - |"), std::string::npos)
      << data::evaluation_markdown(e);
  EXPECT_THROW(data::evaluate_dataset(ConstantPairs({true, true}), "x", "zero", zero),
               data::DataError);
}

// The same rule end to end: a hand-made KITTI 2015 layout, zero flow, Fl = share of |gt| > 3.
TEST_F(EvalCli, KittiFlOfZeroFlowOnAHandMadeDataset) {
  fs::path root = dir / "kitti";
  for (const char* d : {"image_2", "flow_occ", "flow_noc"})
    fs::create_directories(root / "training" / d);
  const int w = 20, h = 10;
  data::FlowField occf(w, h), noc(w, h);
  size_t outliers = 0, valid = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      size_t i = size_t(y) * w + x;
      occf.u()[i] = 0.25f * float(x);  // 0 .. 4.75 px, on the 1/64 grid
      occf.v()[i] = y == 0 ? 3.0f : 0.0f;
      occf.valid[i] = !(x == 19 && y == 9);
    }
  noc = occf;
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    noc.valid[i] = occf.valid[i] && (i % 7 != 0);
    if (!occf.valid[i]) continue;
    ++valid;
    double mag = std::hypot(occf.u()[i], occf.v()[i]);
    if (mag > 3.0) ++outliers;
  }
  data::write_kitti_flow(root / "training/flow_occ/000000_10.png", occf);
  data::write_kitti_flow(root / "training/flow_noc/000000_10.png", noc);
  data::Image img(w, h);
  data::write_image(root / "training/image_2/000000_10.png", img);
  data::write_image(root / "training/image_2/000000_11.png", img);
  nlohmann::json j = eval("--dataset kitti2015 --root " + q(root) + " --method zero");
  ASSERT_TRUE(j.is_object()) << last;
  EXPECT_NEAR(j["pairs"][0]["fl_all"].get<double>(), 100.0 * double(outliers) / double(valid),
              1e-9);
  EXPECT_GT(outliers, 10u);
  EXPECT_TRUE(j["pairs"][0]["epe_occ"].is_number());
}

TEST(Classical, DisAndFarnebackBeatZeroFlowOnRubberWhale) {
  OCCFLOW_REQUIRE_DATA("middlebury/RubberWhale/flow10.flo");
  std::unique_ptr<data::Dataset> ds =
      data::open_dataset("middlebury", testing::shared_data_dir() / "middlebury");
  data::Sample s;
  for (size_t i = 0; i < ds->size(); ++i)
    if (ds->get(i).name.find("RubberWhale") != std::string::npos) s = ds->get(i);
  ASSERT_TRUE(s.flow);
  double zero = data::zero_flow_metrics(*s.flow).epe;
  for (const char* m : {"dis-medium", "farneback"}) {
    data::FlowField f = data::classical_flow(m, s.img1, s.img2);
    ASSERT_EQ(f.w, s.img1.w);
    ASSERT_EQ(f.h, s.img1.h);
    double epe = data::evaluate_flow(f, *s.flow).epe;
    EXPECT_LT(epe, 0.5 * zero) << m << ": " << epe << " vs zero " << zero;
  }
}

TEST(Classical, UnknownMethodsAndSizesAreRejected) {
  data::Image a(16, 8), b(16, 9);
  EXPECT_THROW(data::classical_flow("lucas", a, a), std::invalid_argument);
  EXPECT_THROW(data::classical_flow("dis", a, b), std::invalid_argument);
  EXPECT_TRUE(data::classical_method_available("dis"));
  EXPECT_TRUE(data::classical_unavailable_reason("farneback").empty());
}

}  // namespace
}  // namespace occ

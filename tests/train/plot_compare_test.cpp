// `occflow plot --compare`: runs sharing a label average at the steps all of them validated
// (a step logged twice by a resumed run counts once, its last value), and bad input is an
// error naming the file.
#include "train/plot_compare.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "tests/common/test_data.h"
#include "tests/infer/cli.h"

namespace occ::train {
namespace {

namespace fs = std::filesystem;

fs::path write_log(const fs::path& dir, const std::string& name, const std::string& body) {
  fs::create_directories(dir / name);
  std::ofstream(dir / name / "log.jsonl") << body;
  return dir / name / "log.jsonl";
}

std::string val(int step, double epe, double oof) {
  return fmt::format(R"({{"type":"val","step":{},"epe":{},"epe_oof":{},"zero_epe":8.5,"pairs":2}})"
                     "\n",
                     step, epe, oof);
}

TEST(PlotCompare, SeedsOfALabelAverageAtTheirSharedSteps) {
  const fs::path d = testing::temp_dir("plot-compare");
  const std::string train = R"({"type":"train","step":50,"loss":1.0})"
                            "\n";
  fs::path a1 = write_log(d, "a1", train + val(250, 4, 9) + val(500, 3, 7) + val(500, 2, 6));
  fs::path a2 = write_log(d, "a2", train + val(250, 6, 11) + val(500, 4, 8) + val(750, 1, 1));
  fs::path b = write_log(d, "b", val(250, 5, 10));
  auto c = validation_curves({{"a", {a1, a2}}, {"b", {b}}}, "epe");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].name, "a (x2)");
  ASSERT_EQ(c[0].pts.size(), 2u);  // 750: a1 has no record there
  EXPECT_EQ(c[0].pts[0], (std::pair<double, double>{250, 5}));
  EXPECT_EQ(c[0].pts[1], (std::pair<double, double>{500, 3}));  // a1's last 500: 2
  EXPECT_EQ(c[0].zero_epe, 8.5);
  EXPECT_EQ(c[1].name, "b");
  auto o = validation_curves({{"a", {a1, a2}}}, "epe_oof");
  EXPECT_EQ(o[0].pts[1], (std::pair<double, double>{500, 7}));
  EXPECT_THROW(validation_curves({{"a", {a1}}}, "epe_bogus"), std::runtime_error);
  // No shared step: nothing to average.
  fs::path late = write_log(d, "late", val(1000, 1, 1));
  EXPECT_THROW(validation_curves({{"a", {a1, late}}}, "epe"), std::runtime_error);
  // A log without the metric, and one that is not JSON, are named.
  fs::path none = write_log(d, "none", train);
  try {
    validation_curves({{"n", {none}}}, "epe");
    ADD_FAILURE() << "no validation record accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(none.string()), std::string::npos) << e.what();
  }
  fs::path bad = write_log(d, "bad", val(250, 1, 1) + "{not json\n");
  EXPECT_THROW(validation_curves({{"x", {bad}}}, "epe"), std::runtime_error);
}

TEST(PlotCompare, TheCliWritesOneChartAndRefusesBadInput) {
  const fs::path d = testing::temp_dir("plot-compare-cli");
  write_log(d, "r1", val(250, 4, 9) + val(500, 3, 7));
  write_log(d, "r2", val(250, 6, 11) + val(500, 4, 8));
  const std::string r1 = testing::q(d / "r1"), r2 = testing::q(d / "r2");
  testing::CliResult r =
      testing::run_occflow("plot --compare s=" + r1 + " s=" + r2 + " other=" + r2 +
                               " --metric epe_oof --out " + testing::q(d / "c.png"),
                           d);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("2 lines"), std::string::npos) << r.out;
  cv::Mat img = cv::imread((d / "c.png").string());
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 900);
  r = testing::run_occflow("plot --compare " + r1 + " --out " + testing::q(d / "c.jpg"), d);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("c.jpg"), std::string::npos) << r.out;
  r = testing::run_occflow(
      "plot --compare " + testing::q(d / "missing") + " --out " + testing::q(d / "m.png"), d);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("missing"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "m.png"));
  r = testing::run_occflow("plot " + r1 + " " + r2, d);  // one run's charts take one log
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("--compare"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace occ::train

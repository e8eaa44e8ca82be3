// `occflow infer --adapt N` and `occflow eval --adapt`: the same input and seed give the
// same flow bit for bit, the adapted weights saved and read back give that flow again, a
// frame folder adapts on its own pairs, and a non-finite step or SIGTERM stops the run
// with a clear message and no output left behind.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>

#include "data/image_io.h"
#include "engine/io/safetensors.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"

namespace occ {
namespace {
namespace fs = std::filesystem;
using testing::q;
using testing::run_occflow;

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

class AdaptCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = testing::temp_dir("adapt-cli");
    fs::create_directories(dir / "frames");
    for (int k = 0; k < 3; ++k) {
      data::Image a(90, 70);
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < 70; ++y)
          for (int x = 0; x < 90; ++x)
            a.at(c, y, x) = 0.5f + 0.4f * std::sin(0.3f * (x - 2 * k) + 0.2f * (y - k) + c);
      data::write_image(dir / "frames" / fmt::format("f{}.png", k), a);
    }
    pair = q(dir / "frames/f0.png") + " " + q(dir / "frames/f1.png");
  }
  fs::path dir;
  std::string pair;
};

TEST_F(AdaptCli, IsDeterministicAndTheSavedWeightsGiveTheSameFlow) {
  testing::CliResult r =
      run_occflow("infer " + pair + " --adapt 4 --no-early-stop -o " + q(dir / "a.flo") +
                      " --save-adapted " + q(dir / "adapted.safetensors"),
                  dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("adapted 4 steps"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("loss"), std::string::npos) << r.out;
  r = run_occflow("infer " + pair + " --adapt 4 --no-early-stop -o " + q(dir / "b.flo"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(bytes(dir / "a.flo"), bytes(dir / "b.flo"));
  // Another seed crops elsewhere (the 90 x 70 frame's 64 x 64 crop moves).
  r = run_occflow(
      "infer " + pair + " --adapt 4 --no-early-stop --adapt-seed 9 -o " + q(dir / "c.flo"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(bytes(dir / "a.flo"), bytes(dir / "c.flo"));
  // The saved model: weights only, says where it came from, and predicts the same flow.
  const StFile f = read_safetensors(dir / "adapted.safetensors");
  for (const StTensor& t : f.tensors) EXPECT_NE(t.name.rfind("adam.", 0), 0u) << t.name;
  EXPECT_EQ(f.metadata.at("adapted_from"), "default.safetensors");
  EXPECT_EQ(f.metadata.at("adapt_steps"), "4");
  // It adapted with the shipped model's own loss weights, said so, and keeps them.
  EXPECT_EQ(f.metadata.at("lambdas"),
            read_safetensors(testing::shipped_model()).metadata.at("lambdas"));
  r = run_occflow(
      "infer " + pair + " --model " + q(dir / "adapted.safetensors") + " -o " + q(dir / "d.flo"),
      dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(bytes(dir / "a.flo"), bytes(dir / "d.flo"));
  // Without adaptation the flow differs.
  r = run_occflow("infer " + pair + " -o " + q(dir / "e.flo"), dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(bytes(dir / "a.flo"), bytes(dir / "e.flo"));
}

TEST_F(AdaptCli, AFrameFolderAdaptsOnItsOwnPairs) {
  testing::CliResult r = run_occflow("infer --frames " + q(dir / "frames") + " --out " +
                                         q(dir / "seq") + " --adapt 3 --no-early-stop",
                                     dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("adapting on 2 pairs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("the model's loss weights: photo 0.1, census 0.02, smooth 0.05"),
            std::string::npos)
      << r.out;
  EXPECT_TRUE(fs::exists(dir / "seq/f0.flo"));
  EXPECT_TRUE(fs::exists(dir / "seq/f1.flo"));
}

TEST_F(AdaptCli, ANonFiniteStepStopsItAndNothingIsWritten) {
  testing::CliResult r =
      run_occflow("infer " + pair + " --adapt 5 --inject-fault nonfinite@2 -o " + q(dir / "x.flo") +
                      " --save-adapted " + q(dir / "x.safetensors"),
                  dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("adaptation step 2 of 5 gave a non-finite loss"), std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(dir / "x.flo"));
  EXPECT_FALSE(fs::exists(dir / "x.safetensors"));
}

TEST_F(AdaptCli, SigtermStopsItAndNothingIsWritten) {
  // SIGTERM 6 s in: past start-up, inside an adaptation that would run for minutes.
  const std::string cmd = fmt::format(
      "sh -c 'exec timeout --preserve-status -s TERM 6 {} infer {} --adapt 100000 "
      "--no-early-stop -o {} --save-adapted {}'",
      testing::occflow_binary(), pair, (dir / "t.flo").string(), (dir / "t.safetensors").string());
  const fs::path log = dir / "term.log";
  const int st = std::system((cmd + " > " + q(log) + " 2>&1").c_str());
  const std::string out = bytes(log);
  ASSERT_TRUE(WIFEXITED(st)) << out;
  EXPECT_EQ(WEXITSTATUS(st), 128 + 15) << out;
  EXPECT_NE(out.find("adapting on 1 pair"), std::string::npos) << out;
  EXPECT_NE(out.find("stopped by signal 15 during adaptation; nothing written"), std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(dir / "t.flo"));
  EXPECT_FALSE(fs::exists(dir / "t.safetensors"));
}

TEST_F(AdaptCli, EvalReportsEachStepCountFromOneRun) {
  OCCFLOW_REQUIRE_DATA("middlebury");
  testing::CliResult r = run_occflow(
      "eval --dataset middlebury --root " + q(testing::shared_data_dir() / "middlebury") +
          " --max-pairs 1 --adapt 0,2 --no-early-stop --json " + q(dir / "e.json"),
      dir);
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = testing::read_json(dir / "e.json");
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["method"], "model:default.safetensors adapt 0");
  EXPECT_EQ(j[1]["method"], "model:default.safetensors adapt 2");
  EXPECT_NE(j[0]["overall"]["epe"], j[1]["overall"]["epe"]);
  EXPECT_GT(j[1]["overall"]["seconds"].get<double>(), 0.0);
  EXPECT_NE(r.out.find("eval: adapting each pair alone, with the model's loss weights: photo "
                       "0.1, census 0.02, smooth 0.05"),
            std::string::npos)
      << r.out;
}

}  // namespace
}  // namespace occ

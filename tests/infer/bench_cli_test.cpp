// `occflow bench train`: the JSON issue 9 names (with each segment's declared GFLOP), the
// per-dispatch CSV, and an output folder that does not exist refused before the run.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "tests/infer/cli.h"

namespace occ::testing {
namespace {

std::filesystem::path fresh_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

TEST(BenchCli, TrainWritesTheStepJsonAndEveryDispatch) {
  const auto dir = fresh_dir("occflow_bench_cli");
  const auto js = dir / "bench.json", csv = dir / "dispatches.csv";
  CliResult r = run_occflow(
      fmt::format("bench train --preset lite --batch 1 --size 64x64 --warmup 1 --repeats 1 "
                  "--json {} --dispatch-csv {} --pipelines 3",
                  q(js), q(csv)),
      dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("GFLOP/s"), std::string::npos) << r.out;
  // --pipelines 3: the count and the three slowest builds (the convs), each with its time.
  const auto at = r.out.find(fmt::format(
      "{} pipelines, ", nlohmann::json::parse(std::ifstream(js))["pipelines"].get<int>()));
  ASSERT_NE(at, std::string::npos) << r.out;
  const std::string listed = r.out.substr(at);
  size_t rows_listed = 0;
  for (size_t p = listed.find("\nconv2d_"); p != std::string::npos;
       p = listed.find("\nconv2d_", p + 1))
    ++rows_listed;
  EXPECT_EQ(rows_listed, 3u) << listed;
  const nlohmann::json j = read_json(js);
  for (const char* k : {"device", "preset", "batch", "h", "w", "median_step_ms", "steps_per_s",
                        "segments", "gflop", "pipelines"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GT(j["pipelines"].get<int>(), 10);  // the step's distinct kernels
  EXPECT_EQ(j["preset"], "lite");
  EXPECT_EQ(j["h"], 64);
  EXPECT_GT(j["median_step_ms"].get<double>(), 0.0);
  // The convs declare their work: 3.8 GFLOP for lite b1 64x64, spread over the segments.
  double sum = 0;
  for (const auto& s : j["segments"]) sum += s["gflop"].get<double>();
  EXPECT_GT(j["gflop"].get<double>(), 1.0);
  EXPECT_NEAR(sum, j["gflop"].get<double>(), 1e-6 * sum);
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "index,segment,kernel,workgroups,ms");
  int rows = 0, convs = 0;
  while (std::getline(in, line)) {
    ++rows;
    convs += line.find(",conv2d_conv,") != std::string::npos;
  }
  EXPECT_GT(rows, 500);
  EXPECT_GT(convs, 100);
}

TEST(BenchCli, RefusesAnOutputFolderThatDoesNotExistBeforeRunning) {
  const auto dir = fresh_dir("occflow_bench_cli_bad");
  for (const char* flag : {"--json", "--dispatch-csv"}) {
    const auto bad = dir / "missing" / "out.file";
    CliResult r = run_occflow(
        fmt::format("bench train --preset lite --batch 1 --size 64x64 {} {}", flag, q(bad)), dir);
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_NE(r.out.find(flag), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("does not exist"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("segment"), std::string::npos) << "ran before refusing: " << r.out;
  }
}

}  // namespace
}  // namespace occ::testing

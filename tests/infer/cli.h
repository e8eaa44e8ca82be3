#pragma once
// Runs the built `occflow` binary (OCCFLOW_BINARY under ctest) and a tiny random-initialised
// checkpoint for the inference tests.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "engine/graph/graph.h"
#include "net/config.h"
#include "net/model.h"
#include "net/model_checkpoint.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_context.h"

namespace occ::testing {

struct CliResult {
  int code = -1;
  std::string out;  // stdout and stderr together
};

inline std::string q(const std::filesystem::path& p) {
  return fmt::format("'{}'", p.string());
}

inline CliResult run_occflow(const std::string& args, const std::filesystem::path& dir) {
  const std::string bin = occflow_binary();
  std::filesystem::path log = dir / "cli.log";
  std::string cmd = fmt::format("{} {} > {} 2>&1", q(bin), args, q(log));
  int st = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

inline nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// The lite preset with every width halved (a few hundred kB of weights).
inline net::ModelConfig tiny_config() {
  net::ModelConfig c = net::ModelConfig::preset_named("lite");
  for (auto* v : {&c.pyramid_channels, &c.estimator_widths, &c.context_widths, &c.appflow_encoder,
                  &c.appflow_estimator, &c.appflow_context})
    for (int& x : *v) x = std::max(2, x / 2);
  c.nc = 16;
  c.preset = "custom";
  return c;
}

// The tiny checkpoint's seed: its random flows leave both occlusion classes on the 70 x 50
// test pair (with corr_normalize most seeds' flows are large enough to mark every pixel
// occluded, and the mask test would have nothing to check).
inline constexpr uint64_t kTinySeed = 2;

// Writes a weights-only checkpoint of tiny_config(), random-initialised with `seed`.
inline void write_tiny_checkpoint(const std::filesystem::path& path, uint64_t seed = kTinySeed) {
  Graph g(context());
  net::OccInpFlow model(tiny_config());
  Value img = g.input("images", {2, 3, 64, 64});
  model.forward(g, img, {true});
  g.compile();
  model.initialize(g, seed);
  net::save_model_checkpoint(path, g, model.config(), {{"stage", "3"}}, /*with_optimizer=*/false);
}

// write_tiny_checkpoint once per process (tests/infer/infer_test.cpp).
const std::filesystem::path& tiny_checkpoint();

}  // namespace occ::testing

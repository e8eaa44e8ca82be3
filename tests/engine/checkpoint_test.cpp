// safetensors and checkpoints: round trip, bit-identical resume, and clear errors for
// truncated, corrupted and mismatched files.
#include "engine/io/checkpoint.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "engine/io/safetensors.h"
#include "engine/nn/nn.h"
#include "tests/common/test_context.h"
#include "tests/common/test_data.h"

namespace occ {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}
void spit(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary);
  f << s;
}

// A toy trainable graph: loss = sum over channels of w * x * x2 (elementwise chain).
struct Toy {
  Graph g;
  Value w, b;
  explicit Toy(Shape ws = {1, 2, 1, 1}) : g(testing::context()) {
    w = g.parameter("layer.weight", ws, {ws.c, 1, 1, 1});
    b = g.parameter("layer.bias", {1, 1, 1, 1}, {1});
    Value x = g.input("x", ws);
    Value y = nn::multiply(g, nn::multiply(g, w, x), x);  // w x^2
    Value l = nn::multiply(g, nn::add(g, g.slice_channels(y, 0, 1), g.slice_channels(y, 1, 1)), b);
    g.keep(l, "loss");
    g.backward(l);
    g.set_optimizer({});
    g.compile();
    g.upload("layer.weight", std::vector<float>(ws.numel(), 0.5f));
    g.upload("layer.bias", {1.25f});
    g.upload("x", {0.3f, -0.7f});
  }
  void steps(int n) {
    for (int i = 0; i < n; ++i) {
      g.set_learning_rate(0.01f);
      g.run();
    }
  }
};

TEST(Safetensors, RoundTripAndLayout) {
  fs::path dir = testing::temp_dir("st");
  StFile f;
  f.metadata["config"] = R"({"a": 1})";
  f.add("b.weight", {2, 3}, {1, 2, 3, 4, 5, 6});
  f.add("a.bias", {3}, {-1, 0.5f, 7});
  write_safetensors(dir / "x.safetensors", f);
  std::string raw = slurp(dir / "x.safetensors");
  uint64_t hlen = 0;
  std::memcpy(&hlen, raw.data(), 8);
  EXPECT_EQ((8 + hlen) % 8, 0u);
  EXPECT_NE(raw.find("\"dtype\":\"F32\""), std::string::npos);
  StFile r = read_safetensors(dir / "x.safetensors");
  EXPECT_EQ(r.metadata.at("config"), R"({"a": 1})");
  ASSERT_NE(r.find("b.weight"), nullptr);
  EXPECT_EQ(r.find("b.weight")->shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(r.find("b.weight")->data[5], 6.0f);
  EXPECT_EQ(r.find("a.bias")->data[0], -1.0f);
  fs::remove_all(dir);
}

TEST(Safetensors, BadFilesGiveClearErrors) {
  fs::path dir = testing::temp_dir("stbad");
  StFile f;
  f.add("w", {4}, {1, 2, 3, 4});
  write_safetensors(dir / "ok.safetensors", f);
  std::string raw = slurp(dir / "ok.safetensors");
  auto expect_error = [&](const std::string& bytes, const std::string& needle) {
    spit(dir / "bad.safetensors", bytes);
    try {
      read_safetensors(dir / "bad.safetensors");
      ADD_FAILURE() << "no error for " << needle;
    } catch (const FileError& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find("bad.safetensors"), std::string::npos) << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    }
  };
  expect_error(raw.substr(0, 5), "truncated");
  expect_error(raw.substr(0, raw.size() - 3), "truncated");
  std::string huge = raw;
  huge[7] = char(0x7f);
  expect_error(huge, "absurd");
  std::string notjson = raw;
  notjson[8] = '#';
  expect_error(notjson, "JSON");
  std::string f16 = raw;
  auto pos = f16.find("F32");
  f16.replace(pos, 3, "F16");
  expect_error(f16, "dtype");
  try {
    read_safetensors(dir / "missing.safetensors");
    ADD_FAILURE();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.safetensors"), std::string::npos);
  }
  fs::remove_all(dir);
}

TEST(Checkpoint, ResumeIsBitIdentical) {
  fs::path dir = testing::temp_dir("ckpt");
  Toy straight;
  straight.steps(7);
  Toy first;
  first.steps(3);
  save_checkpoint(dir / "c.safetensors", first.g, {{"stage", "1"}});
  Toy resumed;
  auto meta = load_checkpoint(dir / "c.safetensors", resumed.g);
  EXPECT_EQ(meta.at("stage"), "1");
  EXPECT_EQ(resumed.g.adam_step(), 3u);
  resumed.steps(4);
  auto a = straight.g.read("layer.weight"), b = resumed.g.read("layer.weight");
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), 4 * a.size()), 0);
  EXPECT_EQ(straight.g.read("layer.bias"), resumed.g.read("layer.bias"));
  StFile f = read_safetensors(dir / "c.safetensors");
  EXPECT_NE(f.find("adam.m.layer.weight"), nullptr);
  EXPECT_NE(f.find("adam.v.layer.bias"), nullptr);
  EXPECT_EQ(f.find("layer.bias")->shape, (std::vector<int64_t>{1}));
  fs::remove_all(dir);
}

TEST(Checkpoint, MismatchedModelIsAClearError) {
  fs::path dir = testing::temp_dir("ckptbad");
  Toy small;
  save_checkpoint(dir / "c.safetensors", small.g, {});
  StFile f = read_safetensors(dir / "c.safetensors");
  // Wrong shape.
  for (auto& t : f.tensors)
    if (t.name == "layer.weight") {
      t.shape = {1, 2, 1, 1};
    }
  write_safetensors(dir / "shape.safetensors", f);
  Toy other;
  try {
    load_checkpoint(dir / "shape.safetensors", other.g);
    ADD_FAILURE();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("layer.weight"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("shape"), std::string::npos) << e.what();
  }
  // Missing and unknown tensors.
  StFile g2;
  g2.add("layer.weight", {2, 1, 1, 1}, {1, 2});
  g2.add("other.bias", {1}, {1});
  write_safetensors(dir / "names.safetensors", g2);
  try {
    load_checkpoint(dir / "names.safetensors", other.g);
    ADD_FAILURE();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("layer.bias"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(Checkpoint, AtomicWriteLeavesNoTemporary) {
  fs::path dir = testing::temp_dir("ckptatomic");
  Toy t;
  save_checkpoint(dir / "c.safetensors", t.g, {});
  save_checkpoint(dir / "c.safetensors", t.g, {});  // overwrite in place
  int files = 0;
  for (auto& e : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(e.path().filename(), "c.safetensors");
  }
  EXPECT_EQ(files, 1);
  // Writing into a folder that cannot be created fails cleanly and names the path.
  EXPECT_THROW(save_checkpoint("/proc/occflow-no/c.safetensors", t.g, {}), FileError);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ

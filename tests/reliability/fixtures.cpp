#include "tests/reliability/fixtures.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>

#include "data/image_io.h"
#include "engine/io/safetensors.h"
#include "tests/common/test_data.h"
#include "tests/infer/cli.h"

namespace occ::testing {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary);
  f << s;
  if (!f) throw std::runtime_error("fixtures: cannot write " + p.string());
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}

void must(const CliResult& r, const std::string& what) {
  if (r.code != 0)
    throw std::runtime_error(fmt::format("fixtures: {} failed ({}):\n{}", what, r.code, r.out));
}

// A copy of `from` whose checkpoints/last.safetensors went through `edit`.
void broken_run(const fs::path& from, const fs::path& to,
                const std::function<void(StFile&)>& edit) {
  fs::copy(from, to, fs::copy_options::recursive);
  const fs::path last = to / "checkpoints" / "last.safetensors";
  StFile f = read_safetensors(last);
  edit(f);
  write_safetensors(last, f);
}

void poison_first_weight(StFile& f) {
  for (auto& t : f.tensors)
    if (t.name.rfind("adam.", 0) != 0) {
      t.data[0] = std::nanf("");
      return;
    }
}

// A copy of the synthetic set with 00002_img1.ppm replaced by `replace` (which may remove it).
fs::path synth_variant(const fs::path& F, const std::string& name,
                       const std::function<void(const fs::path&)>& replace) {
  const fs::path dir = F / name;
  fs::copy(F / "synth", dir, fs::copy_options::recursive);
  const fs::path img1 = dir / "data" / "00002_img1.ppm";
  fs::remove(img1);
  replace(img1);
  return dir;
}

void write_synth(const fs::path& F) {
  must(run_occflow(fmt::format("synth --out {} --count 6 --size 72x72 --seed 3 --val-fraction 0",
                               q(F / "synth")),
                   F),
       "synth");
}

fs::path build() {
  const fs::path F = temp_dir("reliability");
  write_synth(F);
  write_text(F / "afile", "a regular file\n");
  fs::create_directories(F / "empty-run");

  // Checkpoints.
  write_tiny_checkpoint(F / "tiny.safetensors");
  {
    StFile f = read_safetensors(F / "tiny.safetensors");
    poison_first_weight(f);
    write_safetensors(F / "nan.safetensors", f);
  }
  fs::create_directories(F / "adir.safetensors");
  {
    std::string bytes(8, '\0');
    const std::string header = "{ this is not json";
    bytes[0] = char(header.size());
    write_text(F / "not-json.safetensors", bytes + header);
  }

  // Configs.
  const json train = tiny_train_config(F / "run", F / "synth");
  write_text(F / "train.json", train.dump(2));
  auto variant = [&](const std::string& file, const std::string& key, const json& v) {
    json j = train;
    j[key] = v;
    write_text(F / file, j.dump(2));
  };
  variant("batch-true.json", "batch", true);
  variant("batch-frac.json", "batch", 1.5);
  variant("seed-neg.json", "seed", -1);
  variant("log-wrap.json", "log_interval", 4294967297ll);
  variant("wd-neg.json", "weight_decay", -1);
  variant("crop-huge.json", "crop", {16384, 16384});
  write_text(F / "not-json.json", "{ this is not json");
  write_text(F / "adapt-unknown.json", R"({"colour": 1})");
  write_text(F / "adapt-lr-bool.json", R"({"lr": true})");

  // A trained run (2 steps, a checkpoint each) and broken copies of it.
  must(run_occflow(fmt::format("train --config {} --quiet", q(F / "train.json")), F), "train");
  broken_run(F / "run", F / "neg-step", [](StFile& f) { f.metadata["step"] = "-3"; });
  broken_run(F / "run", F / "past-end", [](StFile& f) { f.metadata["step"] = "99"; });
  // These two at step 1 of 2, so that --resume has a step left and loads them.
  broken_run(F / "run", F / "nan-run", [](StFile& f) {
    f.metadata["step"] = "1";
    poison_first_weight(f);
  });
  broken_run(F / "run", F / "adam-partial", [](StFile& f) {
    f.metadata["step"] = "1";
    for (size_t i = 0; i < f.tensors.size(); ++i)
      if (f.tensors[i].name.rfind("adam.m.", 0) == 0) {
        f.tensors.erase(f.tensors.begin() + long(i));
        return;
      }
  });

  // Frames and flows.
  fs::copy_file(F / "synth" / "data" / "00001_img1.ppm", F / "img1.ppm");
  fs::copy_file(F / "synth" / "data" / "00001_img2.ppm", F / "img2.ppm");
  data::Image small(64, 48);
  data::write_image(F / "small.ppm", small);
  write_text(F / "garbage.png", std::string(200, 'g'));
  const fs::path good = F / "synth" / "data" / "00001_flow.flo";
  fs::copy_file(good, F / "good.flo");
  const std::string flo = read_text(good);
  write_text(F / "bad-magic.flo", "XXXX" + flo.substr(4));
  write_text(F / "truncated.flo", flo.substr(0, 100));

  // Broken datasets.
  synth_variant(F, "synth-no-img1", [](const fs::path&) {});
  synth_variant(F, "synth-dangling",
                [&](const fs::path& p) { fs::create_symlink(F / "nowhere.ppm", p); });
  synth_variant(F, "synth-dir-frame", [](const fs::path& p) { fs::create_directories(p); });
  fs::copy(F / "synth", F / "synth-nan-gt", fs::copy_options::recursive);
  for (const auto& e : fs::directory_iterator(F / "synth-nan-gt" / "data")) {
    if (e.path().extension() != ".flo") continue;
    std::string bytes = read_text(e.path());
    for (size_t i = 12; i + 4 <= bytes.size(); i += 4) {
      const float nan = std::nanf("");
      std::memcpy(bytes.data() + i, &nan, 4);
    }
    write_text(e.path(), bytes);
  }
  return F;
}

}  // namespace

json tiny_train_config(const fs::path& out, const fs::path& data) {
  // Every width 8: the fewest distinct kernels, so a run's start-up (pipeline compiles on
  // lavapipe, most of these tests' time) is a third shorter than with tiny_config().
  json model = tiny_config().to_json();
  for (const char* k : {"pyramid_channels", "estimator_widths", "context_widths", "appflow_encoder",
                        "appflow_estimator", "appflow_context"})
    for (auto& w : model[k]) w = 8;
  model["nc"] = 8;
  model["preset"] = "custom";
  return {{"model", model},
          {"train", {{{"kind", "synth"}, {"root", data.string()}, {"split", "train"}}}},
          {"val", nullptr},
          {"crop", {64, 64}},
          {"batch", 2},
          {"stages", {{{"name", "stage1"}, {"steps", 2}, {"lr", 1e-4}}}},
          {"log_interval", 1},
          {"val_interval", 0},
          {"checkpoint_interval", 1},
          {"loader_threads", 1},
          {"out_dir", out.string()}};
}

const fs::path& reliability_fixtures() {
  static const fs::path F = build();
  return F;
}

const fs::path& reliability_synth() {
  static const fs::path S = [] {
    const fs::path F = temp_dir("reliability-synth");
    write_synth(F);
    return F / "synth";
  }();
  return S;
}

}  // namespace occ::testing

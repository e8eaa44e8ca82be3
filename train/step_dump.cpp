#include "train/step_dump.h"

#include <fmt/format.h>

#include "engine/io/safetensors.h"
#include "engine/runtime/transfer.h"
#include "train/config_json.h"

namespace occ::train {

std::filesystem::path dump_checkpoint_path(const std::filesystem::path& dump) {
  std::string s = dump.string();
  const std::string ext = ".safetensors";
  if (s.size() > ext.size() && s.compare(s.size() - ext.size(), ext.size(), ext) == 0)
    s.resize(s.size() - ext.size());
  return s + ".checkpoint.safetensors";
}

void write_step_dump(const std::filesystem::path& path, StepGraph& sg, const data::TrainBatch& b,
                     const TrainConfig& cfg, const StageConfig& stage, int step) {
  StFile f;
  const int64_t n = b.n, h = b.h, w = b.w;
  f.add("in.img1", {n, 3, h, w}, b.img1);
  f.add("in.img2", {n, 3, h, w}, b.img2);
  f.add("in.crop1", {n, 3, h, w}, b.crop1);
  f.add("in.crop2", {n, 3, h, w}, b.crop2);
  f.add("in.raw1", {n, 3, int64_t(b.rh), int64_t(b.rw)}, b.raw1);
  f.add("in.raw2", {n, 3, int64_t(b.rh), int64_t(b.rw)}, b.raw2);
  f.add("in.p0", {n, 2}, b.p0);
  auto flow = sg.read("flow"), occ = sg.read("occ");
  size_t half = flow.size() / 2, mhalf = occ.size() / 2;
  f.add("out.flow_f", {n, 2, h, w}, {flow.begin(), flow.begin() + half});
  f.add("out.flow_b", {n, 2, h, w}, {flow.begin() + half, flow.end()});
  f.add("out.occ_f", {n, 1, h, w}, {occ.begin(), occ.begin() + mhalf});
  f.add("out.occ_b", {n, 1, h, w}, {occ.begin() + mhalf, occ.end()});
  auto scalar = [&](const char* name, const char* key) {
    f.add(name, {1}, {key ? sg.read(key)[0] : 0.0f});
  };
  scalar("loss.photo", "loss.photo");
  scalar("loss.census", "loss.census");
  scalar("loss.inpaint", stage.inpainting ? "loss.inpaint" : nullptr);
  scalar("loss.smooth", "loss.smooth");
  scalar("loss.total", "loss.total");
  Graph& g = sg.graph();
  for (const auto& p : g.parameters())
    f.add("grad." + p.name, g.parameter_shape(p.name), download(g.context(), p.grad));
  nlohmann::json cfgj = cfg.model.to_json();
  cfgj["preset"] = cfg.model.preset;
  f.metadata["config"] = cfgj.dump();
  f.metadata["switches"] = nlohmann::json{
      {"refine", stage.refine},
      {"bdw", stage.bdw},
      {"exclude_occlusion", stage.exclude_occlusion},
      {"inpainting",
       stage.inpainting}}.dump();
  f.metadata["lambdas"] = lambdas_to_json(stage.lambdas).dump();
  f.metadata["alpha1"] = fmt::format("{}", cfg.alpha1);
  f.metadata["alpha2"] = fmt::format("{}", cfg.alpha2);
  f.metadata["step"] = std::to_string(step);
  f.metadata["stage"] = stage.name;
  int stage_begin = 0;  // the stage's first global step, for a scheduled lr
  for (const StageConfig& s : cfg.stages) {
    if (&s == &stage || s.name == stage.name) break;
    stage_begin += s.steps;
  }
  f.metadata["lr"] = fmt::format("{}", stage.lr_at(step - stage_begin));
  f.metadata["checkpoint"] = dump_checkpoint_path(path).filename().string();
  f.metadata["inputs"] =
      "in.img1/in.img2: the network input (jittered crops); in.crop1/in.crop2: the un-jittered "
      "crops the losses compare (= in.raw* at offset in.p0); in.p0: x, y per sample";
  write_safetensors(path, f);
}

}  // namespace occ::train

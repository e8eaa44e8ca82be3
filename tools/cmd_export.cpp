// occflow export: a training checkpoint to a weights-only model file (no Adam moments, no
// training RNG state), the form in which models are shipped (models/default.safetensors).
// It keeps what inference and adaptation read of the training: "refine" and "lambdas".
#include <fmt/format.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/io/checkpoint.h"
#include "engine/io/safetensors.h"
#include "net/model_checkpoint.h"
#include "tools/commands.h"
#include "train/config_json.h"

namespace {
namespace fs = std::filesystem;

std::string g_in, g_out, g_note;

// For checkpoints written before they recorded "refine" or "lambdas": each one missing from
// `meta` is derived from the checkpoint's train_config and stage_index, parsed once:
// whether any stage up to its own trained the refinement block, and its own stage's loss
// weights. A checkpoint without those gets "refine" "true" (inference's default) and no
// "lambdas" (adaptation then takes SPEC's).
void derive_training_metadata(const occ::StFile& f, const std::string& path,
                              std::map<std::string, std::string>& meta) {
  const bool refine_missing = !meta.count("refine"), lambdas_missing = !meta.count("lambdas");
  if (!refine_missing && !lambdas_missing) return;
  auto cfg = f.metadata.find("train_config"), idx = f.metadata.find("stage_index");
  if (cfg == f.metadata.end() || idx == f.metadata.end()) {
    if (refine_missing) meta["refine"] = "true";
    return;
  }
  try {
    const nlohmann::json j = nlohmann::json::parse(cfg->second);
    const nlohmann::json& stages = j.at("stages");
    const int own = std::stoi(idx->second);
    if (refine_missing) {
      bool refine = false;
      for (int i = 0; i <= own && i < int(stages.size()); ++i)
        refine = refine || stages.at(size_t(i)).value("refine", false);
      meta["refine"] = refine ? "true" : "false";
    }
    if (lambdas_missing) {
      const nlohmann::json& stage = stages.at(size_t(own));
      occ::loss::Lambdas l;  // SPEC's, overlaid as the training config reads them
      if (stage.contains("lambdas")) occ::train::lambdas_from_json(stage["lambdas"], "lambdas.", l);
      meta["lambdas"] = occ::train::lambdas_to_json(l).dump();
    }
  } catch (const std::exception& e) {
    throw std::invalid_argument(
        fmt::format("{}: metadata train_config / stage_index unreadable ({})", path, e.what()));
  }
}

int run_export() {
  if (!fs::exists(g_in)) throw std::invalid_argument(fmt::format("{}: checkpoint not found", g_in));
  const occ::StFile in = occ::read_safetensors(g_in);
  const occ::net::CheckpointInfo info = occ::net::checkpoint_info(in, g_in);
  occ::require_finite(in, g_in);
  occ::StFile out;
  for (const char* key :
       {"format", "config", "preset", "step", "stage", "rng", "refine", "lambdas"})
    if (auto it = in.metadata.find(key); it != in.metadata.end()) out.metadata[key] = it->second;
  derive_training_metadata(in, g_in, out.metadata);
  out.metadata["exported_from"] = fs::path(g_in).filename().string();
  if (!g_note.empty()) out.metadata["note"] = g_note;
  size_t params = 0;
  for (const occ::StTensor& t : in.tensors) {
    if (t.name.rfind("adam.", 0) == 0) continue;
    out.tensors.push_back(t);
    params += t.data.size();
  }
  occ::write_safetensors(g_out, out);
  fmt::print("wrote {} ({} tensors, {} parameters, step {}, stage {})\n", g_out, out.tensors.size(),
             params, info.step, info.stage);
  return 0;
}

occ::tools::Registration reg(
    [](CLI::App& app) {
      auto* s = app.add_subcommand("export", "Write a checkpoint's weights alone (a model file)");
      s->add_option("checkpoint", g_in, "Training checkpoint (.safetensors)")->required();
      s->add_option("-o,--out", g_out, "Output model file (.safetensors)")->required();
      s->add_option("--note", g_note, "A line of text kept in the file's metadata");
      return s;
    },
    run_export);

}  // namespace

#include "net/model_checkpoint.h"

#include <fmt/format.h>

namespace occ::net {
namespace {

CheckpointInfo info_from(const std::map<std::string, std::string>& meta,
                         const std::filesystem::path& path) {
  CheckpointInfo info;
  info.metadata = meta;
  auto it = meta.find("config");
  if (it == meta.end())
    throw FileError(fmt::format("{}: no model config in the metadata (not an occflow checkpoint?)",
                                path.string()));
  try {
    nlohmann::json j = nlohmann::json::parse(it->second);
    if (auto p = meta.find("preset"); p != meta.end() && !j.contains("preset"))
      j["preset"] = p->second;
    bool defaulted = false;
    info.config = ModelConfig::from_stored_json(j, &defaulted);
    if (defaulted)
      fmt::print(stderr,
                 "note: {}: the stored model config has no 'corr_normalize' (written before "
                 "SPEC §2.2 step 3 normalised the features): loaded as 'none'\n",
                 path.string());
  } catch (const std::exception& e) {
    throw FileError(fmt::format("{}: invalid model config: {}", path.string(), e.what()));
  }
  if (auto s = meta.find("step"); s != meta.end()) {
    // A step count: digits only, below 2^31 (a negative one once made --resume train
    // "negative" steps and hang the loader).
    const std::string& v = s->second;
    const bool digits =
        !v.empty() && v.size() <= 10 && v.find_first_not_of("0123456789") == std::string::npos;
    if (!digits || std::stoll(v) > kMaxCheckpointStep)
      throw FileError(fmt::format("{}: metadata step '{}' is not a step count (0 to {})",
                                  path.string(), v, kMaxCheckpointStep));
    info.step = std::stoll(v);
  }
  if (auto s = meta.find("stage"); s != meta.end()) info.stage = s->second;
  return info;
}

}  // namespace

void save_model_checkpoint(const std::filesystem::path& path, Graph& g, const ModelConfig& cfg,
                           std::map<std::string, std::string> extra, bool with_optimizer) {
  nlohmann::json j = cfg.to_json();
  j["preset"] = cfg.preset;
  extra["config"] = j.dump();
  extra["preset"] = cfg.preset;
  extra["format"] = "occflow-checkpoint-1";
  save_checkpoint(path, g, extra, with_optimizer);
}

CheckpointInfo read_checkpoint_info(const std::filesystem::path& path) {
  return checkpoint_info(read_safetensors(path), path);
}

CheckpointInfo checkpoint_info(const StFile& file, const std::filesystem::path& path) {
  return info_from(file.metadata, path);
}

CheckpointInfo load_model_checkpoint(const std::filesystem::path& path, Graph& g,
                                     bool with_optimizer) {
  StFile f = read_safetensors(path);
  CheckpointInfo info = info_from(f.metadata, path);
  load_into(f, path, g, with_optimizer);
  return info;
}

}  // namespace occ::net
